#include "motion.h"

#include <math.h>

static double angle_at(const motion *m, double t)
{
    if (m->rate == 0.0 || m->start_s < 0.0 || t <= m->start_s) {
        return 0.0;
    }
    return m->rate * (t - m->start_s);
}

void motion_truth(const motion *m, double t, double q[4])
{
    double half = angle_at(m, t) / 2.0;
    q[0] = cos(half);
    for (int i = 0; i < 3; i++) {
        q[1 + i] = m->axis[i] * sin(half);
    }
}

void motion_measure(const motion *m, double t, double gyro[3], double accel[3])
{
    int moving = m->rate != 0.0 && m->start_s >= 0.0 && t > m->start_s;
    /* Rotating about its own fixed axis, the body rate is that axis times the rate. */
    for (int i = 0; i < 3; i++) {
        gyro[i] = moving ? m->axis[i] * m->rate : 0.0;
    }
    /* World up seen in the sensor frame: the third row of the rotation matrix. */
    double q[4];
    motion_truth(m, t, q);
    double w = q[0], x = q[1], y = q[2], z = q[3];
    accel[0] = MOTION_G * 2.0 * (x * z - w * y);
    accel[1] = MOTION_G * 2.0 * (y * z + w * x);
    accel[2] = MOTION_G * (w * w - x * x - y * y + z * z);
}
