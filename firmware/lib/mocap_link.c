#include "mocap_link.h"

#include "mocap_frame.h"

void mocap_link_init(mocap_link *l, mocap_link_protocol protocol)
{
    l->len = 0;
    l->delimiter = protocol == MOCAP_LINK_BINARY ? 0x00 : '\n';
    l->max_len = protocol == MOCAP_LINK_BINARY ? MOCAP_FRAME_MAX_RUN + 1u : MOCAP_LINK_MAX_UNIT;
    l->streaming = 0;
    l->overflowed = 0;
    l->heard = 0;
    l->last_heard_ms = 0;
    l->last_start_ms = 0;
    l->forwarded = 0;
    l->dropped = 0;
}

uint8_t mocap_link_start_byte(mocap_link *l, uint32_t now_ms)
{
    if (l->streaming) {
        return 0;
    }
    l->streaming = 1;
    l->last_heard_ms = now_ms;
    l->last_start_ms = now_ms;
    return 1;
}

uint8_t mocap_link_slave_byte(mocap_link *l, uint8_t b, uint32_t now_ms)
{
    if (!l->streaming) {
        return 0;
    }
    if (b == l->delimiter) {
        uint8_t was_overflowed = l->overflowed;
        uint8_t n = l->len;
        l->len = 0;
        l->overflowed = 0;
        if (was_overflowed) {
            l->dropped++;
            return 0;
        }
        /* An empty binary frame carries nothing; a blank text line is worth forwarding no
         * more. */
        if (n == 0 || (l->delimiter == '\n' && n == 1 && l->unit[0] == '\r')) {
            return 0;
        }
        l->unit[n] = b;
        l->heard = 1;
        l->last_heard_ms = now_ms;
        l->forwarded++;
        return (uint8_t)(n + 1);
    }
    if (l->overflowed) {
        return 0;
    }
    if (l->len + 1u >= l->max_len) {
        l->overflowed = 1;
        l->len = 0;
        return 0;
    }
    l->unit[l->len++] = b;
    return 0;
}

uint8_t mocap_link_slave_silent(const mocap_link *l, uint32_t now_ms)
{
    return l->streaming && (uint32_t)(now_ms - l->last_heard_ms) >= MOCAP_LINK_SILENT_MS;
}

uint8_t mocap_link_should_restart_slave(mocap_link *l, uint32_t now_ms)
{
    if (!mocap_link_slave_silent(l, now_ms) ||
        (uint32_t)(now_ms - l->last_start_ms) < MOCAP_LINK_SILENT_MS) {
        return 0;
    }
    l->last_start_ms = now_ms;
    return 1;
}
