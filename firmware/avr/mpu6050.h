/* A minimal MPU-6050 driver over the polled I2C master in twi_master.c (400 kHz): the registers
 * this firmware uses, from InvenSense's register map (RM-MPU-6000A). Raw counts in the
 * chip's own axes (the sensor frame), accelerometer +1 g on the axis facing up at rest. */
#ifndef MOCAP_MPU6050_H
#define MOCAP_MPU6050_H

#include <stdint.h>

#define MPU6050_ADDRESS 0x68 /* AD0 low, as on the GY-521 board */

#define MPU6050_SMPLRT_DIV 0x19
#define MPU6050_CONFIG 0x1A
#define MPU6050_GYRO_CONFIG 0x1B
#define MPU6050_ACCEL_CONFIG 0x1C
#define MPU6050_ACCEL_XOUT_H 0x3B /* 14 bytes: accel x, y, z, temperature, gyro x, y, z */
#define MPU6050_PWR_MGMT_1 0x6B
#define MPU6050_WHO_AM_I 0x75
#define MPU6050_WHO_AM_I_VALUE 0x68

/* Resets and configures the chip: PLL clock from the x gyro, 1 kHz internal sampling,
 * digital low-pass `dlpf` (CONFIG's DLPF_CFG, 1..6), ranges as FS_SEL / AFS_SEL codes.
 * Returns false if no MPU-6050 answers. Enables the I2C bus itself. */
bool mpu6050_begin(uint8_t gyro_code, uint8_t accel_code, uint8_t dlpf);

/* Reads the latest gyro and accel counts in one burst. Returns false on a bus error. */
bool mpu6050_read(int16_t gyro[3], int16_t accel[3]);

#endif
