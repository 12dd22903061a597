/* On-board orientation: Mahony's nonlinear complementary filter in single precision, fed
 * gyroscope and accelerometer samples (6D, heading relative). Small enough for the AVR at
 * 200 Hz (about 1 ms per update at 16 MHz).
 *
 * Frames and units: inputs in the sensor frame, angular rate in rad/s, specific force in any
 * unit (only its direction is used; reads +up at rest). The state q = {w, x, y, z} rotates
 * vectors from the sensor frame into the Z-up sensor-world frame (v_world = q v_sensor q*).
 * The first accelerometer sample sets the inclination with the smallest rotation that maps
 * the measured up onto world +Z (so heading starts with no twist about the vertical).
 *
 * The gyroscope is corrected by kp * e + ki * integral(e), where e = measured up x
 * estimated up (both unit vectors in the sensor frame): the rotation that turns the
 * estimate towards the measurement. */
#ifndef MOCAP_MAHONY_H
#define MOCAP_MAHONY_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    float q[4];        /* w, x, y, z: sensor -> sensor-world */
    float integral[3]; /* integral of the error, rad/s (the estimated gyro bias, negated) */
    float kp;          /* proportional gain, 1/s */
    float ki;          /* integral gain, 1/s^2 */
    uint8_t started;   /* 0 until the first usable accelerometer sample */
} mocap_mahony;

/* A filter that starts at the first sample. Typical gains: kp 1.0, ki 0.02. */
void mocap_mahony_init(mocap_mahony *f, float kp, float ki);

/* Sets the inclination from one accelerometer sample (see above). Returns 0 if the vector
 * is zero or not finite (the state is unchanged). */
uint8_t mocap_mahony_start(mocap_mahony *f, const float accel[3]);

/* One step of dt seconds (dt > 0). A zero or non-finite accelerometer reading skips the
 * correction; a non-finite gyro reading or dt skips the sample. */
void mocap_mahony_update(mocap_mahony *f, const float gyro[3], const float accel[3], float dt);

#ifdef __cplusplus
}
#endif

#endif
