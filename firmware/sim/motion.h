/* Scripted motion of the simulated sensor: at rest, flat (sensor = world, Z up) until
 * `start_s`, then a constant-rate rotation about a fixed unit axis. Gives the truth
 * (quaternion sensor -> world), and what an ideal IMU measures in the sensor frame:
 * angular rate (rad/s) and specific force (m/s², +g up at rest). Times in seconds of
 * simulated time. */
#ifndef MOCAP_SIM_MOTION_H
#define MOCAP_SIM_MOTION_H

#define MOTION_G 9.80665

typedef struct {
    double axis[3]; /* unit vector, sensor = world frame at the start */
    double rate;    /* rad/s, 0 for none */
    double start_s; /* when the rotation starts; negative while not yet scheduled */
} motion;

/* Quaternion {w, x, y, z} of the sensor at time t. */
void motion_truth(const motion *m, double t, double q[4]);

/* Ideal gyroscope (rad/s) and accelerometer (m/s²) readings at time t. */
void motion_measure(const motion *m, double t, double gyro[3], double accel[3]);

#endif
