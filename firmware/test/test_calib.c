/* Calibration against a simulated biased, noisy sensor; the EEPROM record. */
#include "check.h"

#include "mocap_calib.h"

#include <stdlib.h>
#include <string.h>

static uint32_t rng = 2463534242u;

/* Roughly Gaussian noise (sum of four uniforms), standard deviation about `sigma` counts. */
static int16_t noise(int sigma)
{
    int32_t sum = 0;
    for (int i = 0; i < 4; i++) {
        rng ^= rng << 13;
        rng ^= rng >> 17;
        rng ^= rng << 5;
        sum += (int32_t)(rng % 2001u) - 1000;
    }
    return (int16_t)(sum * sigma / 1155);
}

void test_calib_converges_on_a_biased_noisy_sensor(void)
{
    /* Gyro bias in counts at ±250 °/s (about -3 .. +2 °/s), accel bias in counts at ±2 g. */
    const int16_t gyro_bias[3] = {-393, 120, 262};
    const int16_t accel_bias[3] = {410, -655, 820};
    mocap_offsets off;
    memset(&off, 0, sizeof off);
    int iterations = 0, converged = 0;
    while (iterations < 10 && !converged) {
        mocap_calib_sums s;
        mocap_calib_sums_reset(&s);
        for (int k = 0; k < 1000; k++) {
            int16_t g[3], a[3];
            for (int i = 0; i < 3; i++) {
                g[i] = (int16_t)(gyro_bias[i] + noise(6));
                a[i] = (int16_t)(accel_bias[i] + noise(60) + (i == 2 ? MOCAP_CALIB_ONE_G : 0));
            }
            mocap_calib_sums_add(&s, &off, g, a);
        }
        converged = mocap_calib_step(&off, &s, 1, 8);
        iterations++;
    }
    CHECK_MSG(converged && iterations <= 3, "converged %d after %d", converged, iterations);
    for (int i = 0; i < 3; i++) {
        CHECK_MSG(abs(off.gyro[i] - gyro_bias[i]) <= 1, "gyro %d: %d", i, off.gyro[i]);
        CHECK_MSG(abs(off.accel[i] - accel_bias[i]) <= 8, "accel %d: %d", i, off.accel[i]);
    }
    mocap_calib_sums empty;
    mocap_calib_sums_reset(&empty);
    mocap_offsets before = off;
    CHECK(mocap_calib_step(&off, &empty, 1, 8) == 0);
    CHECK(memcmp(&before, &off, sizeof off) == 0);
}

void test_calib_offsets_convert_between_ranges(void)
{
    CHECK(mocap_offset_at_range(1000, 0, 0) == 1000);
    CHECK(mocap_offset_at_range(1000, 2, 0) == 250);
    CHECK(mocap_offset_at_range(-1002, 2, 0) == -251); /* -250.5 rounds away from zero */
    CHECK(mocap_offset_at_range(1000, 3, 0) == 125);
    CHECK(mocap_offset_at_range(-393, 0, 1) == -393);
    CHECK(mocap_offset_at_range(-393, 1, 1) == -197);
    /* 3 °/s is 393 counts at 131 LSB/(°/s) and 49.2 at 16.4. */
    CHECK(mocap_offset_at_range(393, 3, 1) == 49);
    CHECK(mocap_offset_at_range(32767, 3, 1) == 4102);
}

void test_store_roundtrips_and_rejects_bad_records(void)
{
    mocap_offsets off = {{-393, 120, 262}, {410, -655, -32768}}, back;
    uint8_t rec[MOCAP_STORE_LEN];
    mocap_store_pack(&off, rec);
    CHECK(rec[0] == 'M' && rec[1] == 'O' && rec[2] == MOCAP_STORE_VERSION);
    CHECK(mocap_store_unpack(rec, &back) == MOCAP_STORE_OK);
    CHECK(memcmp(&off, &back, sizeof off) == 0);
    uint8_t bad[MOCAP_STORE_LEN];
    memcpy(bad, rec, sizeof bad);
    bad[7] ^= 0x10;
    CHECK(mocap_store_unpack(bad, &back) == MOCAP_STORE_BAD_CRC);
    memcpy(bad, rec, sizeof bad);
    bad[2] = 9;
    CHECK(mocap_store_unpack(bad, &back) == MOCAP_STORE_BAD_VERSION);
    memset(bad, 0xFF, sizeof bad);
    CHECK(mocap_store_unpack(bad, &back) == MOCAP_STORE_EMPTY);
}
