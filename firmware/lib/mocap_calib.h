/* Calibration math and the EEPROM record of the offsets.
 *
 * The procedure (the thesis' method): with the sensor lying still and flat (+Z up), let it
 * settle, discard the first readings, average N readings with the current offsets applied,
 * move the offsets by the remaining mean error, and repeat until every mean is within a
 * threshold of its target: 0 for the gyroscope axes and accel x, y; +1 g for accel z.
 *
 * Offsets are raw counts at the finest ranges, ±250 °/s (131 LSB per °/s) and ±2 g
 * (16384 LSB per g), and are subtracted from the raw readings. mocap_offset_at_range converts
 * them for the range the main sketch streams at. */
#ifndef MOCAP_CALIB_H
#define MOCAP_CALIB_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Counts of 1 g at ±2 g, the calibration's accelerometer range. */
#define MOCAP_CALIB_ONE_G 16384

typedef struct {
    int16_t gyro[3];  /* counts at ±250 °/s */
    int16_t accel[3]; /* counts at ±2 g */
} mocap_offsets;

/* Sums of offset-corrected readings, gyro x, y, z then accel x, y, z. */
typedef struct {
    int32_t sum[6];
    uint16_t count;
} mocap_calib_sums;

void mocap_calib_sums_reset(mocap_calib_sums *s);

/* Adds one raw reading (counts at the calibration ranges) with `off` subtracted. */
void mocap_calib_sums_add(mocap_calib_sums *s, const mocap_offsets *off, const int16_t gyro[3],
                          const int16_t accel[3]);

/* Mean error of axis i (0-2 gyro, 3-5 accel) against its target, in counts (rounded). */
int16_t mocap_calib_error(const mocap_calib_sums *s, uint8_t axis);

/* One iteration: returns 1 when every |error| is within its threshold (offsets unchanged),
 * else moves `off` by the errors and returns 0. Returns 0 and changes nothing when no
 * readings were summed. */
uint8_t mocap_calib_step(mocap_offsets *off, const mocap_calib_sums *s, uint8_t gyro_threshold,
                         uint8_t accel_threshold);

/* An offset in counts at the finest range converted to range `code` (0-3, the register's
 * FS_SEL / AFS_SEL), rounded to nearest. */
int16_t mocap_offset_at_range(int16_t fine_counts, uint8_t code, uint8_t is_gyro);

/* EEPROM record: "MO", version 1, reserved 0, gyro[3], accel[3] (i16 little-endian),
 * CRC-16/CCITT-FALSE of the first 16 bytes (little-endian). */
#define MOCAP_STORE_LEN 18u
#define MOCAP_STORE_VERSION 1u

void mocap_store_pack(const mocap_offsets *off, uint8_t out[MOCAP_STORE_LEN]);

/* Why a record was not loaded. */
typedef enum {
    MOCAP_STORE_OK = 0,
    MOCAP_STORE_EMPTY = 1,       /* no "MO" magic: never calibrated (erased EEPROM is 0xFF) */
    MOCAP_STORE_BAD_VERSION = 2, /* written by another firmware version */
    MOCAP_STORE_BAD_CRC = 3      /* corrupted */
} mocap_store_result;

mocap_store_result mocap_store_unpack(const uint8_t in[MOCAP_STORE_LEN], mocap_offsets *off);

#ifdef __cplusplus
}
#endif

#endif
