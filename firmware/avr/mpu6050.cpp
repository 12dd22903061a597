#include "mpu6050.h"

#include <Arduino.h>

#include "twi_master.h"

static bool write_register(uint8_t reg, uint8_t value)
{
    return twi_master_write(MPU6050_ADDRESS, reg, &value, 1) == TWI_MASTER_OK;
}

bool mpu6050_begin(uint8_t gyro_code, uint8_t accel_code, uint8_t dlpf)
{
    twi_master_begin(400000);
    uint8_t who = 0;
    if (twi_master_read(MPU6050_ADDRESS, MPU6050_WHO_AM_I, &who, 1) != TWI_MASTER_OK ||
        who != MPU6050_WHO_AM_I_VALUE) {
        return false;
    }
    if (!write_register(MPU6050_PWR_MGMT_1, 0x80)) { /* DEVICE_RESET */
        return false;
    }
    delay(100);
    return write_register(MPU6050_PWR_MGMT_1, 0x01)                   /* awake, PLL x gyro */
           && write_register(MPU6050_SMPLRT_DIV, 0)                    /* 1 kHz with DLPF */
           && write_register(MPU6050_CONFIG, dlpf & 7u)                /* DLPF_CFG */
           && write_register(MPU6050_GYRO_CONFIG, (gyro_code & 3u) << 3) /* FS_SEL */
           && write_register(MPU6050_ACCEL_CONFIG, (accel_code & 3u) << 3); /* AFS_SEL */
}

bool mpu6050_read(int16_t gyro[3], int16_t accel[3])
{
    uint8_t b[14];
    if (twi_master_read(MPU6050_ADDRESS, MPU6050_ACCEL_XOUT_H, b, sizeof b) != TWI_MASTER_OK) {
        return false;
    }
    /* Big-endian pairs; bytes 6-7 are the temperature, unused. */
    for (uint8_t i = 0; i < 3; i++) {
        accel[i] = (int16_t)(((uint16_t)b[2 * i] << 8) | b[2 * i + 1]);
        gyro[i] = (int16_t)(((uint16_t)b[8 + 2 * i] << 8) | b[8 + 2 * i + 1]);
    }
    return true;
}
