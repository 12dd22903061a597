/* Connects the simulated AVR's UART 0 to the outside: a pseudo-terminal (what the Rust
 * ingest opens, like /dev/rfcomm0) or standard output. Bytes the firmware sends are queued
 * and written out without blocking the simulation unless the reader falls far behind;
 * bytes from the pty are handed to the UART's receiver. */
#ifndef MOCAP_SIM_UART_LINK_H
#define MOCAP_SIM_UART_LINK_H

#include <stddef.h>
#include <stdint.h>

#include "sim_avr.h"

typedef struct {
    avr_t *avr;
    avr_irq_t *to_avr;
    int out_fd;      /* pty master or stdout */
    int in_fd;       /* pty master, or -1 */
    int slave_fd;    /* held open so the pty keeps its settings and never hangs up */
    char path[128];  /* pty slave path */
    uint8_t queue[1 << 16];
    size_t queued;
    uint64_t bytes_out, bytes_in;
    uint64_t first_in_cycle;  /* when the first byte was received, 0 before */
    uint64_t first_out_cycle; /* when the firmware sent its first byte, 0 before */
    /* Stop marker: set when the output so far contains `until` (may be NULL). */
    const char *until;
    size_t until_matched;
    int until_seen;
} uart_link;

/* Opens a raw pty (path in l->path) or, with use_pty 0, writes to stdout. Returns 0 or -1. */
int uart_link_open(uart_link *l, avr_t *avr, int use_pty);

/* Moves queued output out and, if accept_input, pty input in (else it waits in the pty);
 * blocks only while the queue is full. */
void uart_link_poll(uart_link *l, int accept_input);

/* Hands `b` to the UART's receiver as if it arrived on the wire. */
void uart_link_inject(uart_link *l, uint8_t b);

/* Writes everything still queued (blocking). */
void uart_link_flush(uart_link *l);

#endif
