/* bevy_mocap calibration sketch: finds the MPU-6050's gyro and accel offsets and stores
 * them in EEPROM, where the mocap_sensor sketch loads them at boot.
 *
 * Procedure (the thesis' method, math in lib/mocap_calib.c): lay the sensor flat (+Z up)
 * and still, open the serial port at 115200 baud (through the HC-05 or a USB adapter) and
 * send any byte. The sketch lets the sensor settle, discards the first readings, averages
 * N readings with the current offsets applied, moves the offsets by the mean errors, and
 * repeats until every mean is within a threshold of 0 (gyro; accel x, y) or +1 g (accel z).
 * Progress and the result are printed as text; nothing is stored if it does not converge. */
#include <Arduino.h>
#include <EEPROM.h>

#include "mocap_calib.h"
#include "mpu6050.h"

#ifndef MOCAP_CAL_SETTLE_MS
#define MOCAP_CAL_SETTLE_MS 2000 /* let the sensor settle after power-up / handling */
#endif
#ifndef MOCAP_CAL_DISCARD
#define MOCAP_CAL_DISCARD 100 /* first readings, thrown away */
#endif
#ifndef MOCAP_CAL_READINGS
#define MOCAP_CAL_READINGS 500 /* averaged per iteration, one per millisecond */
#endif
#ifndef MOCAP_CAL_MAX_ITERATIONS
#define MOCAP_CAL_MAX_ITERATIONS 20
#endif
/* Thresholds in counts at ±250 °/s (1 count = 0.008 °/s) and ±2 g (8 counts = 0.5 mg). */
#ifndef MOCAP_CAL_GYRO_THRESHOLD
#define MOCAP_CAL_GYRO_THRESHOLD 1
#endif
#ifndef MOCAP_CAL_ACCEL_THRESHOLD
#define MOCAP_CAL_ACCEL_THRESHOLD 8
#endif
#define MOCAP_EEPROM_OFFSETS 0

static void print_axes(const char *label, const int16_t v[3])
{
    Serial.print(label);
    for (uint8_t i = 0; i < 3; i++) {
        Serial.print(' ');
        Serial.print(v[i]);
    }
}

/* Reads one sample, retrying bus errors; counts at ±250 °/s and ±2 g. */
static void read_sample(int16_t gyro[3], int16_t accel[3])
{
    while (!mpu6050_read(gyro, accel)) {
        delay(1);
    }
}

static bool calibrate(mocap_offsets *off)
{
    int16_t gyro[3], accel[3];
    Serial.println(F("settling"));
    delay(MOCAP_CAL_SETTLE_MS);
    for (uint16_t k = 0; k < MOCAP_CAL_DISCARD; k++) {
        read_sample(gyro, accel);
        delay(1);
    }
    for (uint8_t iteration = 1; iteration <= MOCAP_CAL_MAX_ITERATIONS; iteration++) {
        mocap_calib_sums sums;
        mocap_calib_sums_reset(&sums);
        for (uint16_t k = 0; k < MOCAP_CAL_READINGS; k++) {
            uint32_t t = micros();
            read_sample(gyro, accel);
            mocap_calib_sums_add(&sums, off, gyro, accel);
            while ((uint32_t)(micros() - t) < 1000) {
            }
        }
        int16_t e_gyro[3], e_accel[3];
        for (uint8_t i = 0; i < 3; i++) {
            e_gyro[i] = mocap_calib_error(&sums, i);
            e_accel[i] = mocap_calib_error(&sums, 3 + i);
        }
        Serial.print(F("iteration "));
        Serial.print(iteration);
        print_axes(": error gyro", e_gyro);
        print_axes(" accel", e_accel);
        Serial.println();
        if (mocap_calib_step(off, &sums, MOCAP_CAL_GYRO_THRESHOLD, MOCAP_CAL_ACCEL_THRESHOLD)) {
            return true;
        }
    }
    return false;
}

void setup()
{
    Serial.begin(115200);
    Serial.println(F("mocap_calibrate: lay the sensor flat (+Z up) and still, then send any byte"));
    while (Serial.available() <= 0) {
    }
    while (Serial.available() > 0) {
        Serial.read();
    }
    /* The finest ranges: ±250 °/s, ±2 g; DLPF ~43 Hz against vibration. */
    while (!mpu6050_begin(0, 0, 3)) {
        Serial.println(F("no MPU-6050 on I2C (check SDA A4, SCL A5, power); retrying"));
        delay(1000);
    }
    mocap_offsets off = {{0, 0, 0}, {0, 0, 0}};
    if (!calibrate(&off)) {
        Serial.println(F("did not converge: was the sensor moving? nothing stored"));
        return;
    }
    uint8_t record[MOCAP_STORE_LEN];
    mocap_store_pack(&off, record);
    for (uint8_t i = 0; i < MOCAP_STORE_LEN; i++) {
        EEPROM.update(MOCAP_EEPROM_OFFSETS + i, record[i]);
    }
    bool verified = true;
    for (uint8_t i = 0; i < MOCAP_STORE_LEN; i++) {
        verified = verified && EEPROM.read(MOCAP_EEPROM_OFFSETS + i) == record[i];
    }
    print_axes("offsets gyro", off.gyro);
    print_axes(" accel", off.accel);
    Serial.println(F(" (counts at 250 deg/s, 2 g)"));
    Serial.print(F("gyro bias deg/s"));
    for (uint8_t i = 0; i < 3; i++) {
        Serial.print(' ');
        Serial.print(off.gyro[i] / 131.0f, 3);
    }
    Serial.println();
    Serial.println(verified ? F("calibration stored in EEPROM") : F("EEPROM write failed"));
}

void loop()
{
}
