/* The start/forward state machine of a master. */
#include "check.h"

#include "mocap_frame.h"
#include "mocap_link.h"

#include <string.h>

/* Feeds `n` bytes; copies every completed unit to `out` (returns the total length). */
static int feed(mocap_link *l, const uint8_t *bytes, int n, uint32_t now, uint8_t *out)
{
    int total = 0;
    for (int i = 0; i < n; i++) {
        uint8_t m = mocap_link_slave_byte(l, bytes[i], now);
        if (m) {
            memcpy(out + total, l->unit, m);
            total += m;
        }
    }
    return total;
}

void test_link_waits_for_start_then_forwards_whole_frames(void)
{
    mocap_link l;
    mocap_link_init(&l, MOCAP_LINK_BINARY);
    uint8_t a[MOCAP_FRAME_MAX_WIRE], b[MOCAP_FRAME_MAX_WIRE], out[256];
    const int16_t g[3] = {1, 0, -1}, acc[3] = {0, 0, 4096};
    int na = mocap_frame_raw(a, 's', 7, 5000, 3, 2, g, acc, NULL);
    int nb = mocap_frame_status(b, 's', 8, 6000, 3700, 0);
    /* Before the start: nothing is forwarded. */
    CHECK(feed(&l, a, na, 0, out) == 0);
    CHECK(mocap_link_start_byte(&l, 10) == 1);
    CHECK(mocap_link_start_byte(&l, 11) == 0);
    /* A frame whose start was missed is cut at its delimiter and not forwarded whole... the
     * tail before the delimiter is forwarded as one (corrupt) unit the host rejects; from the
     * next delimiter on, frames arrive whole. */
    uint8_t stream[128];
    int n = 0;
    stream[n++] = 0x00; /* a sender's flush */
    memcpy(stream + n, a, (size_t)na);
    n += na;
    stream[n++] = 0x00; /* an empty frame */
    memcpy(stream + n, b, (size_t)nb);
    n += nb;
    int m = feed(&l, stream, n, 20, out);
    CHECK(m == na + nb);
    CHECK(memcmp(out, a, (size_t)na) == 0 && memcmp(out + na, b, (size_t)nb) == 0);
    CHECK(l.forwarded == 2);
    CHECK(!mocap_link_slave_silent(&l, 20 + MOCAP_LINK_SILENT_MS - 1));
}

void test_link_drops_overlong_runs_and_resynchronises(void)
{
    mocap_link l;
    mocap_link_init(&l, MOCAP_LINK_BINARY);
    mocap_link_start_byte(&l, 0);
    uint8_t junk[200], out[256], a[MOCAP_FRAME_MAX_WIRE];
    memset(junk, 0x55, sizeof junk);
    const int16_t q[4] = {16384, 0, 0, 0};
    int na = mocap_frame_orientation(a, 's', 1, 2, q);
    CHECK(feed(&l, junk, 200, 1, out) == 0);
    CHECK(feed(&l, a, na, 1, out) == 0); /* its delimiter ends the junk */
    CHECK(l.dropped == 1);
    CHECK(feed(&l, a, na, 1, out) == na && memcmp(out, a, (size_t)na) == 0);
    /* Exactly 64 bytes without a delimiter are still a unit; 65 are not. */
    junk[64] = 0;
    CHECK(feed(&l, junk, 65, 1, out) == 65);
    junk[64] = 0x55;
    junk[65] = 0;
    CHECK(feed(&l, junk, 66, 1, out) == 0);
    CHECK(l.dropped == 2);
}

void test_link_forwards_text_lines(void)
{
    mocap_link l;
    mocap_link_init(&l, MOCAP_LINK_TEXT);
    mocap_link_start_byte(&l, 0);
    const char *text = "s1.00;0.00;0.00;0.00\r\n\r\ns0.71;0.71;0.00;0.00\r\n";
    uint8_t out[128];
    int n = feed(&l, (const uint8_t *)text, (int)strlen(text), 5, out);
    const char *expected = "s1.00;0.00;0.00;0.00\r\ns0.71;0.71;0.00;0.00\r\n";
    CHECK(n == (int)strlen(expected) && memcmp(out, expected, (size_t)n) == 0);
    /* 96 bytes before the LF pass, 97 are dropped. */
    uint8_t line[100];
    memset(line, 'x', sizeof line);
    line[96] = '\n';
    CHECK(feed(&l, line, 97, 5, out) == 97);
    line[96] = 'x';
    line[97] = '\n';
    CHECK(feed(&l, line, 98, 5, out) == 0);
}

void test_link_restarts_a_silent_slave(void)
{
    mocap_link l;
    mocap_link_init(&l, MOCAP_LINK_BINARY);
    uint32_t t0 = 0xFFFFFF00u; /* millis() wraps during the test */
    CHECK(!mocap_link_slave_silent(&l, t0));
    mocap_link_start_byte(&l, t0);
    CHECK(!mocap_link_slave_silent(&l, t0 + 999));
    CHECK(!mocap_link_should_restart_slave(&l, t0 + 999));
    CHECK(mocap_link_slave_silent(&l, t0 + 1000));
    CHECK(mocap_link_should_restart_slave(&l, t0 + 1000));
    CHECK(!mocap_link_should_restart_slave(&l, t0 + 1500));
    CHECK(mocap_link_should_restart_slave(&l, t0 + 2000));
    /* The slave answers: no longer silent, no more restarts. */
    const uint8_t unit[] = {0x02, 0x11, 0x00};
    uint8_t out[8];
    CHECK(feed(&l, unit, 3, t0 + 2100, out) == 3);
    CHECK(!mocap_link_slave_silent(&l, t0 + 3000));
    CHECK(!mocap_link_should_restart_slave(&l, t0 + 3050));
}
