#define _GNU_SOURCE
#include "uart_link.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

#include "avr_uart.h"

static void on_uart_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    uart_link *l = param;
    uint8_t b = (uint8_t)value;
    if (l->queued == sizeof l->queue) {
        uart_link_flush(l);
    }
    l->queue[l->queued++] = b;
    if (l->bytes_out++ == 0) {
        l->first_out_cycle = l->avr->cycle ? l->avr->cycle : 1;
    }
    if (l->until && !l->until_seen) {
        if (b == (uint8_t)l->until[l->until_matched]) {
            if (l->until[++l->until_matched] == 0) {
                l->until_seen = 1;
            }
        } else {
            l->until_matched = b == (uint8_t)l->until[0] ? 1 : 0;
        }
    }
}

int uart_link_open(uart_link *l, avr_t *avr, int use_pty)
{
    memset(l, 0, sizeof *l);
    l->avr = avr;
    l->in_fd = -1;
    l->slave_fd = -1;
    l->out_fd = STDOUT_FILENO;
    if (use_pty) {
        int master = posix_openpt(O_RDWR | O_NOCTTY);
        if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) {
            perror("mocap_sim: pty");
            return -1;
        }
        const char *name = ptsname(master);
        if (!name) {
            perror("mocap_sim: ptsname");
            return -1;
        }
        snprintf(l->path, sizeof l->path, "%s", name);
        l->slave_fd = open(l->path, O_RDWR | O_NOCTTY);
        struct termios t;
        if (l->slave_fd < 0 || tcgetattr(l->slave_fd, &t) != 0) {
            perror("mocap_sim: pty slave");
            return -1;
        }
        cfmakeraw(&t);
        tcsetattr(l->slave_fd, TCSANOW, &t);
        fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
        l->out_fd = master;
        l->in_fd = master;
    }
    /* simavr would otherwise echo the UART to its console and throttle polling loops. */
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    l->to_avr = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_output, l);
    return 0;
}

void uart_link_inject(uart_link *l, uint8_t b)
{
    if (l->first_in_cycle == 0) {
        l->first_in_cycle = l->avr->cycle ? l->avr->cycle : 1;
    }
    l->bytes_in++;
    avr_raise_irq(l->to_avr, b);
}

/* Writes what it can; with `block`, waits until everything is out. */
static void drain(uart_link *l, int block)
{
    size_t done = 0;
    int stalls = 0;
    while (done < l->queued) {
        ssize_t n = write(l->out_fd, l->queue + done, l->queued - done);
        if (n > 0) {
            done += (size_t)n;
        } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
            if (!block) {
                break;
            }
            struct pollfd p = {.fd = l->out_fd, .events = POLLOUT};
            if (poll(&p, 1, 100) == 0 && ++stalls == 30) {
                /* Nobody has read for 3 s: drop the output rather than hang. */
                fprintf(stderr, "mocap_sim: the pty reader stopped reading; dropping output\n");
                done = l->queued;
            }
        } else {
            /* The reader is gone for good (EIO): drop the output, keep simulating. */
            done = l->queued;
        }
    }
    memmove(l->queue, l->queue + done, l->queued - done);
    l->queued -= done;
}

void uart_link_flush(uart_link *l)
{
    drain(l, 1);
}

void uart_link_poll(uart_link *l, int accept_input)
{
    drain(l, l->queued > sizeof l->queue / 2);
    if (l->in_fd < 0 || !accept_input) {
        return;
    }
    uint8_t buf[64];
    ssize_t n = read(l->in_fd, buf, sizeof buf);
    for (ssize_t i = 0; i < n; i++) {
        uart_link_inject(l, buf[i]);
    }
}
