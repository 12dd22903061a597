/* On-board fusion against known motions, errors in degrees. */
#include "check.h"

#include "mocap_mahony.h"

#include <math.h>

#define DEG (3.14159265358979f / 180.0f)

/* Angle in degrees between the filter's orientation and q = {w, x, y, z}. */
static float angle_to(const mocap_mahony *f, const float q[4])
{
    float dot = fabsf(f->q[0] * q[0] + f->q[1] * q[1] + f->q[2] * q[2] + f->q[3] * q[3]);
    if (dot > 1.0f) {
        dot = 1.0f;
    }
    return 2.0f * acosf(dot) / DEG;
}

/* Angle in degrees between the world vertical the filter sees in the sensor frame and `up`:
 * the inclination error, blind to heading. */
static float inclination_error(const mocap_mahony *f, const float up[3])
{
    float w = f->q[0], x = f->q[1], y = f->q[2], z = f->q[3];
    float v[3] = {2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z};
    float n = sqrtf(up[0] * up[0] + up[1] * up[1] + up[2] * up[2]);
    float c = (v[0] * up[0] + v[1] * up[1] + v[2] * up[2]) / n;
    return acosf(c > 1.0f ? 1.0f : c) / DEG;
}

/* Rotation by `angle` about x, and the up vector it implies in the sensor frame. */
static void about_x(float angle, float q[4], float up[3])
{
    q[0] = cosf(angle / 2);
    q[1] = sinf(angle / 2);
    q[2] = q[3] = 0;
    up[0] = 0;
    up[1] = sinf(angle) * 9.81f;
    up[2] = cosf(angle) * 9.81f;
}

void test_mahony_follows_rotation_about_x(void)
{
    mocap_mahony f;
    mocap_mahony_init(&f, 1.0f, 0.02f);
    const float rate = 90 * DEG, dt = 1.0f / 200;
    const float gyro[3] = {rate, 0, 0};
    float worst = 0;
    for (int k = 0; k <= 800; k++) {
        float q[4], up[3];
        about_x(rate * dt * (float)k, q, up);
        if (k == 0) {
            CHECK(mocap_mahony_start(&f, up));
        } else {
            mocap_mahony_update(&f, gyro, up, dt);
        }
        float e = angle_to(&f, q);
        worst = e > worst ? e : worst;
    }
    CHECK_MSG(worst < 0.5f, "worst error %.3f deg over 4 s at 90 deg/s", worst);
}

void test_mahony_starts_from_inclination(void)
{
    mocap_mahony f;
    mocap_mahony_init(&f, 1.0f, 0.0f);
    float q[4], up[3];
    about_x(-50 * DEG, q, up);
    CHECK(mocap_mahony_start(&f, up));
    CHECK_MSG(angle_to(&f, q) < 0.01f, "%.4f deg", angle_to(&f, q));
    /* Upside down. */
    about_x(180 * DEG, q, up);
    up[1] = 0;
    CHECK(mocap_mahony_start(&f, up));
    CHECK_MSG(angle_to(&f, q) < 0.01f, "%.4f deg", angle_to(&f, q));
    const float zero[3] = {0, 0, 0};
    CHECK(!mocap_mahony_start(&f, zero));
}

void test_mahony_corrects_a_wrong_start_and_gyro_bias(void)
{
    mocap_mahony f;
    mocap_mahony_init(&f, 1.0f, 0.05f);
    float q[4], up[3];
    about_x(30 * DEG, q, up);
    /* Started at identity (a wrong inclination by 30 deg), lying still at 30 deg about x,
     * with a gyroscope that reads 2 deg/s on x and y. Heading drifts with the vertical part
     * of the bias (unobservable without a magnetometer), so only inclination is checked. */
    const float level[3] = {0, 0, 9.81f};
    CHECK(mocap_mahony_start(&f, level));
    const float biased[3] = {2 * DEG, 2 * DEG, 0};
    for (int k = 0; k < 200 * 60; k++) {
        mocap_mahony_update(&f, biased, up, 1.0f / 200);
        if (k == 200 * 5) {
            CHECK_MSG(inclination_error(&f, up) < 5.0f, "after 5 s: %.2f deg",
                      inclination_error(&f, up));
        }
    }
    CHECK_MSG(inclination_error(&f, up) < 0.2f, "after 60 s: %.3f deg", inclination_error(&f, up));
    /* The integral has learnt the bias on x (horizontal, so observable). */
    CHECK_MSG(fabsf(f.integral[0] + 2 * DEG) < 0.2f * DEG, "%.4f", f.integral[0] / DEG);
}

void test_mahony_skips_bad_samples(void)
{
    mocap_mahony f;
    mocap_mahony_init(&f, 1.0f, 0.02f);
    const float up[3] = {0, 0, 1}, gyro[3] = {0.1f, 0, 0};
    mocap_mahony_update(&f, gyro, up, 0.005f);
    mocap_mahony s = f;
    const float nan3[3] = {NAN, 0, 0};
    mocap_mahony_update(&f, nan3, up, 0.005f);
    mocap_mahony_update(&f, gyro, up, 0.0f);
    mocap_mahony_update(&f, gyro, up, -1.0f);
    CHECK(f.q[0] == s.q[0] && f.q[1] == s.q[1]);
    /* A NaN or zero accelerometer only skips the correction. */
    mocap_mahony_update(&f, gyro, nan3, 0.005f);
    const float zero[3] = {0, 0, 0};
    mocap_mahony_update(&f, gyro, zero, 0.005f);
    CHECK(f.q[1] > s.q[1] && isfinite(f.q[0]) && isfinite(f.q[1]));
    float n = f.q[0] * f.q[0] + f.q[1] * f.q[1] + f.q[2] * f.q[2] + f.q[3] * f.q[3];
    CHECK(fabsf(n - 1) < 1e-5f);
}
