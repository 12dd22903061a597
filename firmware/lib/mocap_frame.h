/* Binary protocol (v2) frames, as specified in docs/PROTOCOL.md: a body of
 * type/flags, sensor id, sequence number, device time (µs), payload and CRC-16, all
 * little-endian, COBS-stuffed and ended by one 0x00. The Rust decoder is the reference
 * (crates/mocap_core/src/protocol/binary.rs); tests/vectors/wire.txt holds shared bytes. */
#ifndef MOCAP_FRAME_H
#define MOCAP_FRAME_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MOCAP_TYPE_ORIENTATION 0x1u /* w, x, y, z as Q14 i16 */
#define MOCAP_TYPE_RAW6 0x2u        /* gyro x, y, z; accel x, y, z as i16 counts */
#define MOCAP_TYPE_RAW9 0x3u        /* raw 6-axis, then magnetometer at 0.1 µT per count */
#define MOCAP_TYPE_STATUS 0x4u      /* battery mV (u16), status flags (u8) */

/* Status flags (docs/PROTOCOL.md). */
#define MOCAP_STATUS_OFFSETS_LOADED 0x01u
#define MOCAP_STATUS_BATTERY_LOW 0x02u
#define MOCAP_STATUS_SLAVE_SILENT 0x04u
#define MOCAP_STATUS_FIFO_OVERFLOW 0x08u

/* Header: type/flags, id, sequence, time. CRC: 2 bytes. */
#define MOCAP_FRAME_HEADER 7u
#define MOCAP_FRAME_CRC 2u
/* Longest frame on the wire (raw 9-axis): 27-byte body + COBS code + delimiter. */
#define MOCAP_FRAME_MAX_WIRE 29u
/* Receivers reject a run of more bytes than this without a delimiter. */
#define MOCAP_FRAME_MAX_RUN 64u

/* Q14 (16384 = 1.0) of a quaternion component: rounded to nearest (halves away from zero),
 * saturated to the i16 range, NaN -> 0. Matches the host's `binary::quantise`. */
int16_t mocap_q14(float component);

/* Each encoder writes one complete frame, delimiter included, to `wire` (at least
 * MOCAP_FRAME_MAX_WIRE bytes) and returns its length. */

/* Orientation sensor -> sensor-world, q = {w, x, y, z} in Q14. */
uint8_t mocap_frame_orientation(uint8_t *wire, uint8_t id, uint8_t seq, uint32_t time_us,
                                const int16_t q[4]);

/* Raw counts in the sensor frame at the given full-scale range codes (the MPU-6050's FS_SEL
 * and AFS_SEL values). `mag` NULL gives a raw 6-axis frame, else raw 9-axis. */
uint8_t mocap_frame_raw(uint8_t *wire, uint8_t id, uint8_t seq, uint32_t time_us,
                        uint8_t gyro_code, uint8_t accel_code, const int16_t gyro[3],
                        const int16_t accel[3], const int16_t *mag);

/* Status report: supply voltage in mV and MOCAP_STATUS_* flags. */
uint8_t mocap_frame_status(uint8_t *wire, uint8_t id, uint8_t seq, uint32_t time_us,
                           uint16_t battery_mv, uint8_t flags);

#ifdef __cplusplus
}
#endif

#endif
