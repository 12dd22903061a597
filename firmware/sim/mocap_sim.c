/* mocap_sim: runs sensor firmware (an AVR ELF built by this Makefile) in simavr as an
 * ATmega328P at 16 MHz, with a simulated MPU-6050 on I2C following a scripted motion and
 * the hardware UART on a pseudo-terminal (or stdout), so the real host ingest can read it.
 *
 *   mocap_sim --firmware build/mocap_sensor.elf [options]
 *     --stdout             UART output to stdout instead of a pty
 *     --start-at S         inject the start byte 's' at S s of simulated time
 *     --seconds S          stop after S s of simulated time (default: run until killed)
 *     --run-after-start S  stop S s of simulated time after the first received byte
 *     --until TEXT         stop once the firmware has printed TEXT
 *     --rotate X,Y,Z,DPS   after the start (see --motion-delay), rotate about axis X,Y,Z
 *                          (sensor frame, normalised) at DPS °/s
 *     --motion-delay S     seconds of rest between the first received byte and the rotation
 *                          (default 0.5)
 *     --gyro-bias X,Y,Z    °/s added to the gyroscope
 *     --accel-bias X,Y,Z   g added to the accelerometer
 *     --noise              datasheet-like noise: 0.05 °/s and 4 mg rms
 *     --eeprom FILE        EEPROM image: loaded at boot if FILE exists, saved at exit
 *     --role master|slave  level on the role jumper pin D4 (default master: open, high)
 *     --slave FILE.elf     a slave board wired to the master's SoftwareSerial pins (10/11),
 *                          its own simulated MPU-6050 (same bias and noise settings)
 *     --slave-rotate X,Y,Z,DPS   the slave's rotation (default: the master's)
 *     --realtime           pace the simulation to the wall clock (for watching it live, e.g.
 *                          with `mocap monitor`); tests run it as fast as it goes
 *     --boot S             pty input waits until S s of simulated time (default 0.3), as if
 *                          the host connected to a sensor already switched on: bytes sent
 *                          before the firmware enables its UART would be lost
 *
 * Reports on stderr, one `mocap_sim: ...` line each: the pty path, when the start byte
 * arrived, when the firmware sent its first byte and when the rotations begin (simulated
 * µs, which the firmware's micros() follows), and at the end how fast the simulation ran
 * against real time. */
#define _GNU_SOURCE
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_eeprom.h"
#include "avr_ioport.h"
#include "motion.h"
#include "mpu6050_part.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "uart_link.h"

#define F_CPU 16000000UL
#define EEPROM_SIZE 1024
/* simavr 1.6 rejects an access that reaches the last EEPROM byte (and its ioctl returns -1
 * on success, -2 on a bad argument), so images cover the first 1023 bytes. */
#define EEPROM_ACCESS (EEPROM_SIZE - 1)

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static double wall_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int parse3(const char *s, double v[3])
{
    return sscanf(s, "%lf,%lf,%lf", &v[0], &v[1], &v[2]) == 3 ? 0 : -1;
}

static void usage(void)
{
    fprintf(stderr, "usage: mocap_sim --firmware FILE.elf [--stdout] [--start-at S] [--seconds S] "
                    "[--run-after-start S] [--until TEXT] [--rotate X,Y,Z,DPS] [--motion-delay S] [--gyro-bias X,Y,Z] "
                    "[--accel-bias X,Y,Z] [--noise] [--eeprom FILE] [--role master|slave] [--boot S] [--realtime] [--slave FILE.elf] [--slave-rotate X,Y,Z,DPS]\n");
    exit(2);
}

static void load_eeprom(avr_t *avr, const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        return;
    }
    uint8_t image[EEPROM_SIZE];
    size_t n = fread(image, 1, sizeof image, f);
    fclose(f);
    if (n > EEPROM_ACCESS) {
        n = EEPROM_ACCESS;
    }
    avr_eeprom_desc_t d = {.ee = image, .offset = 0, .size = (uint32_t)n};
    if (n == 0 || avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d) == -2) {
        fprintf(stderr, "mocap_sim: cannot load the EEPROM from %s\n", path);
        exit(1);
    }
    fprintf(stderr, "mocap_sim: EEPROM loaded from %s (%zu bytes)\n", path, n);
}

static void save_eeprom(avr_t *avr, const char *path)
{
    uint8_t image[EEPROM_SIZE];
    memset(image, 0xFF, sizeof image);
    avr_eeprom_desc_t d = {.ee = image, .offset = 0, .size = EEPROM_ACCESS};
    if (avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &d) == -2) {
        fprintf(stderr, "mocap_sim: cannot read the EEPROM\n");
        return;
    }
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(image, 1, sizeof image, f) != sizeof image) {
        perror("mocap_sim: saving the EEPROM");
    }
    if (f) {
        fclose(f);
    }
}

/* Loads `firmware` into a new ATmega328P at 16 MHz, 5 V. Exits on failure. */
static avr_t *boot_board(const char *firmware)
{
    /* simavr reports what it loads on stdout, which may carry the UART: keep it on stderr. */
    fflush(stdout);
    int saved_stdout = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(firmware, &fw) != 0) {
        fprintf(stderr, "mocap_sim: cannot read %s\n", firmware);
        exit(1);
    }
    avr_t *avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "mocap_sim: simavr has no atmega328p\n");
        exit(1);
    }
    avr_init(avr);
    avr->frequency = F_CPU;
    avr->vcc = avr->avcc = avr->aref = 5000; /* mV: a 5 V Pro Mini */
    avr->log = 0;
    avr_load_firmware(avr, &fw);
    fflush(stdout);
    dup2(saved_stdout, STDOUT_FILENO);
    close(saved_stdout);
    return avr;
}

/* A rotation from --rotate's X,Y,Z,DPS (axis normalised); none for a zero rate or axis. */
static motion motion_from(const double rotate[4])
{
    motion m = {{1, 0, 0}, 0, -1};
    double norm = sqrt(rotate[0] * rotate[0] + rotate[1] * rotate[1] + rotate[2] * rotate[2]);
    if (rotate[3] != 0 && norm > 0) {
        for (int i = 0; i < 3; i++) {
            m.axis[i] = rotate[i] / norm;
        }
        m.rate = rotate[3] * M_PI / 180.0;
    }
    return m;
}

static void set_errors(mpu6050_part *mpu, const double gyro_bias[3], const double accel_bias[3],
                       int noise)
{
    for (int i = 0; i < 3; i++) {
        mpu->gyro_bias[i] = gyro_bias[i] * M_PI / 180.0;
        mpu->accel_bias[i] = accel_bias[i] * MOTION_G;
    }
    if (noise) {
        mpu->gyro_noise = 0.05 * M_PI / 180.0;
        mpu->accel_noise = 0.004 * MOTION_G;
    }
}

static void set_jumper(avr_t *avr, int master)
{
    /* The role jumper on D4: open (pulled up) for a master, to GND for a slave. An
     * "external" level holds whatever the firmware does with the pin's pull-up. */
    avr_ioport_external_t jumper = {.name = 'D', .mask = 1 << 4, .value = master ? 1 << 4 : 0};
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('D'), &jumper);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 4), master ? 1 : 0);
}

int main(int argc, char **argv)
{
    const char *firmware = NULL, *eeprom = NULL, *until = NULL, *slave_firmware = NULL;
    double slave_rotate[4] = {0, 0, 0, 0};
    int use_pty = 1, master = 1, noise = 0, realtime = 0;
    double start_at = -1, seconds = 0, motion_delay = 0.5, run_after_start = 0, boot = 0.3;
    double rotate[4] = {0, 0, 0, 0}, gyro_bias[3] = {0, 0, 0}, accel_bias[3] = {0, 0, 0};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--stdout")) {
            use_pty = 0;
        } else if (!strcmp(a, "--noise")) {
            noise = 1;
        } else if (!strcmp(a, "--realtime")) {
            realtime = 1;
        } else if (!v) {
            usage();
        } else if (!strcmp(a, "--firmware")) {
            firmware = v, i++;
        } else if (!strcmp(a, "--slave")) {
            slave_firmware = v, i++;
        } else if (!strcmp(a, "--slave-rotate")) {
            if (sscanf(v, "%lf,%lf,%lf,%lf", &slave_rotate[0], &slave_rotate[1], &slave_rotate[2],
                       &slave_rotate[3]) != 4) {
                usage();
            }
            i++;
        } else if (!strcmp(a, "--eeprom")) {
            eeprom = v, i++;
        } else if (!strcmp(a, "--until")) {
            until = v, i++;
        } else if (!strcmp(a, "--start-at")) {
            start_at = atof(v), i++;
        } else if (!strcmp(a, "--seconds")) {
            seconds = atof(v), i++;
        } else if (!strcmp(a, "--boot")) {
            boot = atof(v), i++;
        } else if (!strcmp(a, "--run-after-start")) {
            run_after_start = atof(v), i++;
        } else if (!strcmp(a, "--motion-delay")) {
            motion_delay = atof(v), i++;
        } else if (!strcmp(a, "--rotate")) {
            if (sscanf(v, "%lf,%lf,%lf,%lf", &rotate[0], &rotate[1], &rotate[2], &rotate[3]) != 4) {
                usage();
            }
            i++;
        } else if (!strcmp(a, "--gyro-bias")) {
            if (parse3(v, gyro_bias)) {
                usage();
            }
            i++;
        } else if (!strcmp(a, "--accel-bias")) {
            if (parse3(v, accel_bias)) {
                usage();
            }
            i++;
        } else if (!strcmp(a, "--role")) {
            if (strcmp(v, "master") && strcmp(v, "slave")) {
                usage();
            }
            master = !strcmp(v, "master"), i++;
        } else {
            usage();
        }
    }
    if (!firmware) {
        usage();
    }

    avr_t *avr = boot_board(firmware);
    if (eeprom) {
        load_eeprom(avr, eeprom);
    }
    motion m = motion_from(rotate);
    mpu6050_part mpu;
    mpu6050_part_init(&mpu, avr, &m);
    set_errors(&mpu, gyro_bias, accel_bias, noise);

    /* A slave on the SoftwareSerial pins: D11 (PB3, TX) of each board drives D10 (PB2, RX) of
     * the other. Both boards run in lockstep on one simulated clock. */
    avr_t *slave = NULL;
    motion slave_motion = motion_from(slave_rotate[3] != 0 ? slave_rotate : rotate);
    static mpu6050_part slave_mpu;
    if (slave_firmware) {
        slave = boot_board(slave_firmware);
        mpu6050_part_init(&slave_mpu, slave, &slave_motion);
        slave_mpu.rng ^= 0x5A5A5A5A5A5A5A5AULL; /* its own noise */
        set_errors(&slave_mpu, gyro_bias, accel_bias, noise);
        set_jumper(slave, 0);
        avr_connect_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 3),
                        avr_io_getirq(slave, AVR_IOCTL_IOPORT_GETIRQ('B'), 2));
        avr_connect_irq(avr_io_getirq(slave, AVR_IOCTL_IOPORT_GETIRQ('B'), 3),
                        avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 2));
    }

    uart_link link;
    if (uart_link_open(&link, avr, use_pty) != 0) {
        return 1;
    }
    link.until = until;
    set_jumper(avr, master);
    if (use_pty) {
        fprintf(stderr, "mocap_sim: pty %s\n", link.path);
    }
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    signal(SIGPIPE, SIG_IGN);

    const uint64_t poll_every = F_CPU / 2000; /* 0.5 ms of simulated time */
    uint64_t next_poll = poll_every;
    uint64_t end_cycle = seconds > 0 ? (uint64_t)(seconds * F_CPU) : UINT64_MAX;
    uint64_t start_cycle = start_at >= 0 ? (uint64_t)(start_at * F_CPU) : UINT64_MAX;
    uint64_t boot_cycle = (uint64_t)(boot * F_CPU);
    int reported_start = 0, reported_output = 0;
    double wall0 = wall_seconds();
    int state = cpu_Running;
    while (!stop_requested && avr->cycle < end_cycle && !link.until_seen) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            break;
        }
        while (slave && slave->cycle < avr->cycle) {
            int s = avr_run(slave);
            if (s == cpu_Done || s == cpu_Crashed) {
                fprintf(stderr, "mocap_sim: the slave's firmware stopped\n");
                state = s;
                break;
            }
        }
        if (state == cpu_Done || state == cpu_Crashed) {
            break;
        }
        if (avr->cycle < next_poll) {
            continue;
        }
        next_poll = avr->cycle + poll_every;
        if (realtime) {
            double ahead = (double)avr->cycle / F_CPU - (wall_seconds() - wall0);
            if (ahead > 0.002) {
                usleep((useconds_t)(ahead * 1e6));
            }
        }
        if (avr->cycle >= start_cycle) {
            uart_link_inject(&link, 's');
            start_cycle = UINT64_MAX;
        }
        uart_link_poll(&link, avr->cycle >= boot_cycle);
        if (link.first_out_cycle && !reported_output) {
            reported_output = 1;
            fprintf(stderr, "mocap_sim: first output byte at %.0f us\n",
                    (double)link.first_out_cycle * 1e6 / F_CPU);
        }
        if (link.first_in_cycle && !reported_start) {
            reported_start = 1;
            double t0 = (double)link.first_in_cycle / F_CPU;
            fprintf(stderr, "mocap_sim: start byte at %.0f us\n", t0 * 1e6);
            if (run_after_start > 0) {
                uint64_t end = link.first_in_cycle + (uint64_t)(run_after_start * F_CPU);
                end_cycle = end < end_cycle ? end : end_cycle;
            }
            slave_motion.start_s = t0 + motion_delay;
            if (slave && slave_motion.rate != 0) {
                fprintf(stderr,
                        "mocap_sim: slave rotation about %.4f,%.4f,%.4f at %.3f deg/s from %.0f us\n",
                        slave_motion.axis[0], slave_motion.axis[1], slave_motion.axis[2],
                        slave_motion.rate * 180.0 / M_PI, slave_motion.start_s * 1e6);
            }
            if (m.rate != 0) {
                m.start_s = t0 + motion_delay;
                fprintf(stderr,
                        "mocap_sim: rotation about %.4f,%.4f,%.4f at %.3f deg/s from %.0f us\n",
                        m.axis[0], m.axis[1], m.axis[2], m.rate * 180.0 / M_PI, m.start_s * 1e6);
            }
        }
    }
    uart_link_flush(&link);
    double wall = wall_seconds() - wall0;
    if (use_pty) {
        usleep(300000); /* let the reader take the last bytes before the pty closes */
    }
    double simulated = (double)avr->cycle / F_CPU;
    fprintf(stderr,
            "mocap_sim: simulated %.3f s in %.3f s wall (%.2fx real time), %llu bytes out, "
            "%u IMU reads, %u slave IMU reads, %s\n",
            simulated, wall, wall > 0 ? simulated / wall : 0.0,
            (unsigned long long)link.bytes_out, mpu.reads, slave ? slave_mpu.reads : 0,
            state == cpu_Crashed ? "firmware crashed" : "ok");
    if (eeprom) {
        save_eeprom(avr, eeprom);
    }
    return state == cpu_Crashed ? 1 : 0;
}
