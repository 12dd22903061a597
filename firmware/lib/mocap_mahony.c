#include "mocap_mahony.h"

#include <math.h>

static uint8_t finite3(const float v[3])
{
    /* NaN fails every comparison; infinities exceed FLT_MAX. */
    for (uint8_t i = 0; i < 3; i++) {
        if (!(v[i] >= -3.4028235e38f && v[i] <= 3.4028235e38f)) {
            return 0;
        }
    }
    return 1;
}

static void normalise4(float q[4])
{
    float n = sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (n > 0.0f) {
        float inv = 1.0f / n;
        for (uint8_t i = 0; i < 4; i++) {
            q[i] *= inv;
        }
    } else {
        q[0] = 1.0f;
        q[1] = q[2] = q[3] = 0.0f;
    }
}

void mocap_mahony_init(mocap_mahony *f, float kp, float ki)
{
    f->q[0] = 1.0f;
    f->q[1] = f->q[2] = f->q[3] = 0.0f;
    f->integral[0] = f->integral[1] = f->integral[2] = 0.0f;
    f->kp = kp;
    f->ki = ki;
    f->started = 0;
}

uint8_t mocap_mahony_start(mocap_mahony *f, const float accel[3])
{
    if (!finite3(accel)) {
        return 0;
    }
    float n = sqrtf(accel[0] * accel[0] + accel[1] * accel[1] + accel[2] * accel[2]);
    if (!(n > 0.0f)) {
        return 0;
    }
    float ax = accel[0] / n, ay = accel[1] / n, az = accel[2] / n;
    /* Shortest rotation from the measured up u to +Z: axis u x Z = (ay, -ax, 0), and
     * q = (1 + u.Z, u x Z) normalised. Upside down (u = -Z) it is half a turn about x. */
    if (az > -0.999999f) {
        f->q[0] = 1.0f + az;
        f->q[1] = ay;
        f->q[2] = -ax;
        f->q[3] = 0.0f;
    } else {
        f->q[0] = 0.0f;
        f->q[1] = 1.0f;
        f->q[2] = 0.0f;
        f->q[3] = 0.0f;
    }
    normalise4(f->q);
    f->integral[0] = f->integral[1] = f->integral[2] = 0.0f;
    f->started = 1;
    return 1;
}

void mocap_mahony_update(mocap_mahony *f, const float gyro[3], const float accel[3], float dt)
{
    if (!finite3(gyro) || !(dt > 0.0f && dt < 1.0e6f)) {
        return;
    }
    if (!f->started && !mocap_mahony_start(f, accel)) {
        return;
    }
    float w = f->q[0], x = f->q[1], y = f->q[2], z = f->q[3];
    float gx = gyro[0], gy = gyro[1], gz = gyro[2];
    float n = finite3(accel)
                  ? sqrtf(accel[0] * accel[0] + accel[1] * accel[1] + accel[2] * accel[2])
                  : 0.0f;
    if (n > 0.0f) {
        float ax = accel[0] / n, ay = accel[1] / n, az = accel[2] / n;
        /* World +Z seen in the sensor frame: the third row of the rotation matrix. */
        float vx = 2.0f * (x * z - w * y);
        float vy = 2.0f * (y * z + w * x);
        float vz = w * w - x * x - y * y + z * z;
        float ex = ay * vz - az * vy;
        float ey = az * vx - ax * vz;
        float ez = ax * vy - ay * vx;
        if (f->ki > 0.0f) {
            f->integral[0] += f->ki * ex * dt;
            f->integral[1] += f->ki * ey * dt;
            f->integral[2] += f->ki * ez * dt;
        }
        gx += f->kp * ex + f->integral[0];
        gy += f->kp * ey + f->integral[1];
        gz += f->kp * ez + f->integral[2];
    }
    /* q += dt/2 * q (0, g): the body rate acts on the right of a sensor -> world rotation. */
    float h = 0.5f * dt;
    f->q[0] = w + h * (-x * gx - y * gy - z * gz);
    f->q[1] = x + h * (w * gx + y * gz - z * gy);
    f->q[2] = y + h * (w * gy - x * gz + z * gx);
    f->q[3] = z + h * (w * gz + x * gy - y * gx);
    normalise4(f->q);
}
