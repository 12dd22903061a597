#include "mpu6050.h"

#include <Arduino.h>
#include <Wire.h>

static bool write_register(uint8_t reg, uint8_t value)
{
    Wire.beginTransmission(MPU6050_ADDRESS);
    Wire.write(reg);
    Wire.write(value);
    return Wire.endTransmission() == 0;
}

/* Reads `n` consecutive registers from `reg` (repeated start, no stop in between). */
static bool read_registers(uint8_t reg, uint8_t *out, uint8_t n)
{
    Wire.beginTransmission(MPU6050_ADDRESS);
    Wire.write(reg);
    if (Wire.endTransmission(false) != 0) {
        return false;
    }
    if (Wire.requestFrom((uint8_t)MPU6050_ADDRESS, n) != n) {
        return false;
    }
    for (uint8_t i = 0; i < n; i++) {
        out[i] = (uint8_t)Wire.read();
    }
    return true;
}

bool mpu6050_begin(uint8_t gyro_code, uint8_t accel_code, uint8_t dlpf)
{
    uint8_t who = 0;
    if (!read_registers(MPU6050_WHO_AM_I, &who, 1) || who != MPU6050_WHO_AM_I_VALUE) {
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
    if (!read_registers(MPU6050_ACCEL_XOUT_H, b, sizeof b)) {
        return false;
    }
    /* Big-endian pairs; bytes 6-7 are the temperature, unused. */
    for (uint8_t i = 0; i < 3; i++) {
        accel[i] = (int16_t)(((uint16_t)b[2 * i] << 8) | b[2 * i + 1]);
        gyro[i] = (int16_t)(((uint16_t)b[8 + 2 * i] << 8) | b[8 + 2 * i + 1]);
    }
    return true;
}
