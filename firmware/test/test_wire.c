/* Wire encoders: CRC, COBS, Q14, Arduino float printing, and the shared vectors in
 * tests/vectors/wire.txt that the Rust decoder tests check too. */
#include "check.h"

#include "mocap_cobs.h"
#include "mocap_crc16.h"
#include "mocap_frame.h"
#include "mocap_text.h"

#include <stdlib.h>
#include <string.h>

void test_crc_check_value(void)
{
    CHECK(mocap_crc16((const uint8_t *)"123456789", 9) == 0x29B1);
    CHECK(mocap_crc16(NULL, 0) == 0xFFFF);
    /* Continuing a CRC equals computing it in one go. */
    uint16_t crc = mocap_crc16((const uint8_t *)"1234", 4);
    for (const char *p = "56789"; *p; p++) {
        crc = mocap_crc16_update(crc, (uint8_t)*p);
    }
    CHECK(crc == 0x29B1);
}

void test_cobs_known_blocks(void)
{
    uint8_t out[8];
    const uint8_t a[] = {0x11, 0x22, 0x00, 0x33};
    CHECK(mocap_cobs_encode(a, 4, out) == 5);
    CHECK(memcmp(out, "\x03\x11\x22\x02\x33", 5) == 0);
    const uint8_t z[] = {0x00};
    CHECK(mocap_cobs_encode(z, 1, out) == 2 && out[0] == 1 && out[1] == 1);
    CHECK(mocap_cobs_encode(z, 0, out) == 1 && out[0] == 1);
    const uint8_t zz[] = {0x00, 0x00, 0x05};
    CHECK(mocap_cobs_encode(zz, 3, out) == 4);
    CHECK(memcmp(out, "\x01\x01\x02\x05", 4) == 0);
    uint8_t big[254];
    CHECK(mocap_cobs_encode(big, 254, big) == 0);
}

/* Decodes a COBS block the textbook way, to check the encoder on many inputs. */
static int cobs_decode(const uint8_t *in, int n, uint8_t *out)
{
    int r = 0, w = 0;
    while (r < n) {
        int code = in[r++];
        for (int i = 1; i < code; i++) {
            out[w++] = in[r++];
        }
        if (r < n) {
            out[w++] = 0;
        }
    }
    return w;
}

void test_cobs_never_emits_zero(void)
{
    uint32_t seed = 12345;
    for (int trial = 0; trial < 2000; trial++) {
        uint8_t in[40], enc[41], dec[41];
        int n = trial % 40;
        for (int i = 0; i < n; i++) {
            seed = seed * 1103515245u + 12345u;
            in[i] = (seed >> 16) % 3 == 0 ? 0 : (uint8_t)(seed >> 8);
        }
        uint8_t m = mocap_cobs_encode(in, (uint8_t)n, enc);
        CHECK(m == n + 1);
        CHECK(memchr(enc, 0, m) == NULL);
        CHECK(cobs_decode(enc, m, dec) == n && memcmp(dec, in, (size_t)n) == 0);
    }
}

void test_q14_rounds_and_saturates(void)
{
    CHECK(mocap_q14(1.0f) == 16384);
    CHECK(mocap_q14(-1.0f) == -16384);
    CHECK(mocap_q14(0.5f) == 8192);
    CHECK(mocap_q14(2.5f / 16384.0f) == 3);
    CHECK(mocap_q14(-2.5f / 16384.0f) == -3);
    CHECK(mocap_q14(2.4f / 16384.0f) == 2);
    CHECK(mocap_q14(3.0f) == 32767);
    CHECK(mocap_q14(-3.0f) == -32768);
    CHECK(mocap_q14(0.0f / 0.0f) == 0);
}

static const char *printed(float v, uint8_t decimals)
{
    static char buf[MOCAP_TEXT_MAX_NUMBER + 1];
    uint8_t n = mocap_text_float(buf, v, decimals);
    buf[n] = 0;
    return buf;
}

void test_text_prints_like_arduino(void)
{
    /* The same cases as the host's write_arduino_float test. */
    CHECK(strcmp(printed(1.0f, 2), "1.00") == 0);
    CHECK(strcmp(printed(-0.707f, 2), "-0.71") == 0);
    CHECK(strcmp(printed(0.126f, 2), "0.13") == 0);
    /* Single precision: 0.125 + 0.005f lands just below 0.13, as on the AVR. */
    CHECK(strcmp(printed(0.125f, 2), "0.12") == 0);
    CHECK(strcmp(printed(-0.001f, 2), "-0.00") == 0);
    CHECK(strcmp(printed(0.5f, 0), "1") == 0);
    CHECK(strcmp(printed(0.0f / 0.0f, 2), "nan") == 0);
    CHECK(strcmp(printed(1.0f / 0.0f, 2), "inf") == 0);
    CHECK(strcmp(printed(-1.0f / 0.0f, 2), "inf") == 0);
    CHECK(strcmp(printed(5e9f, 2), "ovf") == 0);
    CHECK(strcmp(printed(0.12345f, 4), "0.1235") == 0);
    CHECK(strcmp(printed(1.999f, 2), "2.00") == 0);
    CHECK(strcmp(printed(4294967040.0f, 0), "4294967040") == 0);
    /* More decimals than supported are clamped to six. */
    CHECK(strlen(printed(-123.456f, 9)) == strlen("-123.") + MOCAP_TEXT_MAX_DECIMALS);
    CHECK(strncmp(printed(-123.456f, 9), "-123.456", 8) == 0);
}

static int parse_hex(const char *s, uint8_t *out, int max)
{
    int n = 0;
    while (*s) {
        char *end;
        long v = strtol(s, &end, 16);
        if (end == s) {
            break;
        }
        if (n == max || v < 0 || v > 255) {
            return -1;
        }
        out[n++] = (uint8_t)v;
        s = end;
    }
    return n;
}

/* Encodes the fields of one vector line with the firmware's encoders; returns the length or
 * -1 for fields it does not understand. */
static int encode_fields(const char *protocol, char *fields, uint8_t *wire)
{
    char *f[16];
    int nf = 0;
    for (char *t = strtok(fields, " \t"); t && nf < 16; t = strtok(NULL, " \t")) {
        f[nf++] = t;
    }
    if (strcmp(protocol, "text") == 0 && nf == 6) {
        float q[4];
        for (int i = 0; i < 4; i++) {
            q[i] = strtof(f[1 + i], NULL);
        }
        return mocap_text_line((char *)wire, (uint8_t)f[0][0], q, (uint8_t)atoi(f[5]));
    }
    if (strcmp(protocol, "binary") != 0 || nf < 4) {
        return -1;
    }
    uint8_t id = (uint8_t)f[0][0];
    uint8_t seq = (uint8_t)strtoul(f[1], NULL, 10);
    uint32_t time_us = (uint32_t)strtoul(f[2], NULL, 10);
    const char *kind = f[3];
    if (strcmp(kind, "quat") == 0 && nf == 8) {
        int16_t q[4];
        for (int i = 0; i < 4; i++) {
            q[i] = mocap_q14(strtof(f[4 + i], NULL));
        }
        return mocap_frame_orientation(wire, id, seq, time_us, q);
    }
    int raw9 = strcmp(kind, "raw9") == 0;
    if ((strcmp(kind, "raw6") == 0 && nf == 12) || (raw9 && nf == 15)) {
        int16_t v[9];
        for (int i = 0; i < (raw9 ? 9 : 6); i++) {
            v[i] = (int16_t)strtol(f[6 + i], NULL, 10);
        }
        return mocap_frame_raw(wire, id, seq, time_us, (uint8_t)atoi(f[4]), (uint8_t)atoi(f[5]),
                               v, v + 3, raw9 ? v + 6 : NULL);
    }
    if (strcmp(kind, "status") == 0 && nf == 6) {
        return mocap_frame_status(wire, id, seq, time_us, (uint16_t)atoi(f[4]),
                                  (uint8_t)atoi(f[5]));
    }
    return -1;
}

static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t') {
        s++;
    }
    char *e = s + strlen(s);
    while (e > s && (e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\n' || e[-1] == '\r')) {
        *--e = 0;
    }
    return s;
}

void test_shared_wire_vectors(void)
{
    FILE *file = fopen(wire_vectors_path, "r");
    CHECK_MSG(file != NULL, "cannot open %s", wire_vectors_path);
    if (!file) {
        return;
    }
    char line[512];
    int line_no = 0, vectors = 0, text = 0, binary = 0;
    while (fgets(line, sizeof line, file)) {
        line_no++;
        char *s = trim(line);
        if (*s == 0 || *s == '#') {
            continue;
        }
        char *bar1 = strchr(s, '|');
        char *bar2 = bar1 ? strchr(bar1 + 1, '|') : NULL;
        CHECK_MSG(bar2 != NULL, "line %d: expected `protocol | fields | bytes`", line_no);
        if (!bar2) {
            continue;
        }
        *bar1 = 0;
        *bar2 = 0;
        char *protocol = trim(s);
        uint8_t expected[128], wire[128];
        int n_expected = parse_hex(bar2 + 1, expected, (int)sizeof expected);
        int n = encode_fields(protocol, trim(bar1 + 1), wire);
        CHECK_MSG(n >= 0 && n_expected >= 0, "line %d: cannot read the vector", line_no);
        if (n < 0 || n_expected < 0) {
            continue;
        }
        int same = n == n_expected && memcmp(wire, expected, (size_t)n) == 0;
        if (!same) {
            fprintf(stderr, "line %d: firmware encoded", line_no);
            for (int i = 0; i < n; i++) {
                fprintf(stderr, " %02x", wire[i]);
            }
            fputc('\n', stderr);
        }
        CHECK_MSG(same, "line %d: bytes differ from tests/vectors/wire.txt", line_no);
        vectors++;
        text += strcmp(protocol, "text") == 0;
        binary += strcmp(protocol, "binary") == 0;
    }
    fclose(file);
    CHECK_MSG(vectors >= 8 && text >= 1 && binary >= 1, "only %d vectors", vectors);
}
