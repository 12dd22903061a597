#include "mocap_calib.h"

#include "mocap_crc16.h"

void mocap_calib_sums_reset(mocap_calib_sums *s)
{
    for (uint8_t i = 0; i < 6; i++) {
        s->sum[i] = 0;
    }
    s->count = 0;
}

void mocap_calib_sums_add(mocap_calib_sums *s, const mocap_offsets *off, const int16_t gyro[3],
                          const int16_t accel[3])
{
    for (uint8_t i = 0; i < 3; i++) {
        s->sum[i] += (int32_t)gyro[i] - off->gyro[i];
        s->sum[3 + i] += (int32_t)accel[i] - off->accel[i];
    }
    s->count++;
}

/* Nearest integer to num / den (den > 0), halves away from zero. */
static int32_t div_round(int32_t num, int32_t den)
{
    return num >= 0 ? (num + den / 2) / den : -((-num + den / 2) / den);
}

int16_t mocap_calib_error(const mocap_calib_sums *s, uint8_t axis)
{
    if (s->count == 0 || axis > 5) {
        return 0;
    }
    int32_t mean = div_round(s->sum[axis], s->count);
    int32_t target = axis == 5 ? MOCAP_CALIB_ONE_G : 0;
    int32_t e = mean - target;
    return (int16_t)(e > 32767 ? 32767 : e < -32768 ? -32768 : e);
}

static int16_t clamp16(int32_t v)
{
    return (int16_t)(v > 32767 ? 32767 : v < -32768 ? -32768 : v);
}

uint8_t mocap_calib_step(mocap_offsets *off, const mocap_calib_sums *s, uint8_t gyro_threshold,
                         uint8_t accel_threshold)
{
    if (s->count == 0) {
        return 0;
    }
    uint8_t within = 1;
    int16_t e[6];
    for (uint8_t i = 0; i < 6; i++) {
        e[i] = mocap_calib_error(s, i);
        int16_t limit = i < 3 ? gyro_threshold : accel_threshold;
        if (e[i] > limit || e[i] < -limit) {
            within = 0;
        }
    }
    if (within) {
        return 1;
    }
    for (uint8_t i = 0; i < 3; i++) {
        off->gyro[i] = clamp16((int32_t)off->gyro[i] + e[i]);
        off->accel[i] = clamp16((int32_t)off->accel[i] + e[3 + i]);
    }
    return 0;
}

int16_t mocap_offset_at_range(int16_t fine_counts, uint8_t code, uint8_t is_gyro)
{
    code &= 3u;
    if (!is_gyro) {
        /* 16384, 8192, 4096, 2048 LSB per g: exact halvings. */
        return (int16_t)div_round(fine_counts, (int32_t)1 << code);
    }
    /* 131, 65.5, 32.8, 16.4 LSB per °/s, scaled by 10 to stay in integers. */
    static const int16_t lsb10[4] = {1310, 655, 328, 164};
    return (int16_t)div_round((int32_t)fine_counts * lsb10[code], 1310);
}

static void put16(uint8_t *p, int16_t v)
{
    p[0] = (uint8_t)((uint16_t)v & 0xFFu);
    p[1] = (uint8_t)((uint16_t)v >> 8);
}

static int16_t get16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}

void mocap_store_pack(const mocap_offsets *off, uint8_t out[MOCAP_STORE_LEN])
{
    out[0] = 'M';
    out[1] = 'O';
    out[2] = MOCAP_STORE_VERSION;
    out[3] = 0;
    for (uint8_t i = 0; i < 3; i++) {
        put16(out + 4 + 2 * i, off->gyro[i]);
        put16(out + 10 + 2 * i, off->accel[i]);
    }
    uint16_t crc = mocap_crc16(out, 16);
    out[16] = (uint8_t)(crc & 0xFFu);
    out[17] = (uint8_t)(crc >> 8);
}

mocap_store_result mocap_store_unpack(const uint8_t in[MOCAP_STORE_LEN], mocap_offsets *off)
{
    if (in[0] != 'M' || in[1] != 'O') {
        return MOCAP_STORE_EMPTY;
    }
    if (in[2] != MOCAP_STORE_VERSION) {
        return MOCAP_STORE_BAD_VERSION;
    }
    uint16_t crc = mocap_crc16(in, 16);
    if (in[16] != (uint8_t)(crc & 0xFFu) || in[17] != (uint8_t)(crc >> 8)) {
        return MOCAP_STORE_BAD_CRC;
    }
    for (uint8_t i = 0; i < 3; i++) {
        off->gyro[i] = get16(in + 4 + 2 * i);
        off->accel[i] = get16(in + 10 + 2 * i);
    }
    return MOCAP_STORE_OK;
}
