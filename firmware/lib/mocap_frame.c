#include "mocap_frame.h"

#include "mocap_cobs.h"
#include "mocap_crc16.h"

#define BODY_MAX (MOCAP_FRAME_HEADER + 18u + MOCAP_FRAME_CRC)

int16_t mocap_q14(float component)
{
    float scaled = component * 16384.0f;
    if (!(scaled == scaled)) {
        return 0;
    }
    if (scaled >= 32767.0f) {
        return 32767;
    }
    if (scaled <= -32768.0f) {
        return -32768;
    }
    /* Round half away from zero, like Rust's f32::round. */
    int32_t truncated = (int32_t)scaled;
    float fraction = scaled - (float)truncated;
    if (fraction >= 0.5f) {
        truncated += 1;
    } else if (fraction <= -0.5f) {
        truncated -= 1;
    }
    if (truncated > 32767) {
        truncated = 32767;
    }
    return (int16_t)truncated;
}

static uint8_t put_i16(uint8_t *body, uint8_t at, int16_t v)
{
    uint16_t u = (uint16_t)v;
    body[at] = (uint8_t)(u & 0xFFu);
    body[at + 1] = (uint8_t)(u >> 8);
    return (uint8_t)(at + 2);
}

static uint8_t put_header(uint8_t *body, uint8_t type, uint8_t flags, uint8_t id, uint8_t seq,
                          uint32_t time_us)
{
    body[0] = (uint8_t)((type << 4) | (flags & 0x0Fu));
    body[1] = id;
    body[2] = seq;
    for (uint8_t i = 0; i < 4; i++) {
        body[3 + i] = (uint8_t)(time_us >> (8 * i));
    }
    return MOCAP_FRAME_HEADER;
}

/* Appends the CRC to the body of `len` bytes, stuffs it into `wire`, adds the delimiter. */
static uint8_t finish(uint8_t *body, uint8_t len, uint8_t *wire)
{
    uint16_t crc = mocap_crc16(body, len);
    body[len] = (uint8_t)(crc & 0xFFu);
    body[len + 1] = (uint8_t)(crc >> 8);
    uint8_t n = mocap_cobs_encode(body, (uint8_t)(len + MOCAP_FRAME_CRC), wire);
    wire[n] = 0;
    return (uint8_t)(n + 1);
}

uint8_t mocap_frame_orientation(uint8_t *wire, uint8_t id, uint8_t seq, uint32_t time_us,
                                const int16_t q[4])
{
    uint8_t body[BODY_MAX];
    uint8_t at = put_header(body, MOCAP_TYPE_ORIENTATION, 0, id, seq, time_us);
    for (uint8_t i = 0; i < 4; i++) {
        at = put_i16(body, at, q[i]);
    }
    return finish(body, at, wire);
}

uint8_t mocap_frame_raw(uint8_t *wire, uint8_t id, uint8_t seq, uint32_t time_us,
                        uint8_t gyro_code, uint8_t accel_code, const int16_t gyro[3],
                        const int16_t accel[3], const int16_t *mag)
{
    uint8_t body[BODY_MAX];
    uint8_t type = mag ? MOCAP_TYPE_RAW9 : MOCAP_TYPE_RAW6;
    uint8_t flags = (uint8_t)((gyro_code & 3u) | ((accel_code & 3u) << 2));
    uint8_t at = put_header(body, type, flags, id, seq, time_us);
    for (uint8_t i = 0; i < 3; i++) {
        at = put_i16(body, at, gyro[i]);
    }
    for (uint8_t i = 0; i < 3; i++) {
        at = put_i16(body, at, accel[i]);
    }
    if (mag) {
        for (uint8_t i = 0; i < 3; i++) {
            at = put_i16(body, at, mag[i]);
        }
    }
    return finish(body, at, wire);
}

uint8_t mocap_frame_status(uint8_t *wire, uint8_t id, uint8_t seq, uint32_t time_us,
                           uint16_t battery_mv, uint8_t flags)
{
    uint8_t body[BODY_MAX];
    uint8_t at = put_header(body, MOCAP_TYPE_STATUS, 0, id, seq, time_us);
    at = put_i16(body, at, (int16_t)battery_mv);
    body[at++] = flags;
    return finish(body, at, wire);
}
