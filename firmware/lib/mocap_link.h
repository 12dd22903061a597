/* The start/forward state machine of a sensor pair (docs/PROTOCOL.md, "Start" and "Master
 * and slave").
 *
 * Nothing is sent until a start byte arrives: for the master from the host (any byte on its
 * Bluetooth link), for the slave from its master. The master passes the start on and
 * forwards its slave's output on its own link in whole units (a frame up to its 0x00 in the
 * binary protocol, a line up to its LF in the text protocol), so the host never sees a
 * slave unit cut by a master one. Slave bytes are collected here until their unit is
 * complete; a run longer than the receivers accept is dropped up to the next delimiter.
 * When the slave stays silent for MOCAP_LINK_SILENT_MS while streaming, the master reports
 * it (status flag) and sends the start again, so a slave that was reset or switched on late
 * joins in. Time is in milliseconds (Arduino's millis(), wrapping). */
#ifndef MOCAP_LINK_H
#define MOCAP_LINK_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MOCAP_LINK_SILENT_MS 1000u
/* Longest unit forwarded: the text receivers' 96-byte line limit plus the LF. */
#define MOCAP_LINK_MAX_UNIT 97u

typedef enum { MOCAP_LINK_TEXT = 0, MOCAP_LINK_BINARY = 1 } mocap_link_protocol;

typedef struct {
    uint8_t unit[MOCAP_LINK_MAX_UNIT];
    uint8_t len;
    uint8_t max_len;    /* longest unit accepted, delimiter included */
    uint8_t delimiter;  /* 0x00 binary, '\n' text */
    uint8_t streaming;  /* a start byte was seen */
    uint8_t overflowed; /* dropping bytes up to the next delimiter */
    uint8_t heard;      /* a unit arrived since streaming started */
    uint32_t last_heard_ms;
    uint32_t last_start_ms;
    uint16_t forwarded; /* units forwarded (wrapping) */
    uint16_t dropped;   /* over-long runs dropped (wrapping) */
} mocap_link;

void mocap_link_init(mocap_link *l, mocap_link_protocol protocol);

/* A byte from upstream (host or master). Returns 1 for the byte that starts streaming
 * (a master then sends MOCAP_LINK_START to its slave), 0 for any later byte. */
uint8_t mocap_link_start_byte(mocap_link *l, uint32_t now_ms);

/* The byte a master sends its slave to start it. */
#define MOCAP_LINK_START ((uint8_t)'s')

/* A byte from the slave (master only). Returns the length of a completed unit, now in
 * l->unit, to be written out whole before the next call; 0 otherwise. Bytes before the
 * start, empty binary frames and over-long runs are discarded. */
uint8_t mocap_link_slave_byte(mocap_link *l, uint8_t b, uint32_t now_ms);

/* While streaming: 1 when no slave unit arrived for MOCAP_LINK_SILENT_MS. */
uint8_t mocap_link_slave_silent(const mocap_link *l, uint32_t now_ms);

/* While streaming and the slave is silent: 1 once per MOCAP_LINK_SILENT_MS, when the master
 * should send MOCAP_LINK_START again. */
uint8_t mocap_link_should_restart_slave(mocap_link *l, uint32_t now_ms);

#ifdef __cplusplus
}
#endif

#endif
