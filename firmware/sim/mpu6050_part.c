#include "mpu6050_part.h"

#include <math.h>
#include <string.h>

#include "avr_twi.h"

#define ADDRESS 0x68
#define REG_SMPLRT_DIV 0x19
#define REG_GYRO_CONFIG 0x1B
#define REG_ACCEL_CONFIG 0x1C
#define REG_DATA 0x3B
#define REG_PWR_MGMT_1 0x6B
#define REG_WHO_AM_I 0x75

static void reset_registers(mpu6050_part *p)
{
    memset(p->regs, 0, sizeof p->regs);
    p->regs[REG_PWR_MGMT_1] = 0x40; /* asleep after power-up */
    p->regs[REG_WHO_AM_I] = ADDRESS;
}

/* xorshift64* and Box-Muller: deterministic Gaussian noise. */
static double uniform(mpu6050_part *p)
{
    p->rng ^= p->rng >> 12;
    p->rng ^= p->rng << 25;
    p->rng ^= p->rng >> 27;
    return ((double)((p->rng * 2685821657736338717ULL) >> 11) + 0.5) / 9007199254740992.0;
}

static double gaussian(mpu6050_part *p)
{
    return sqrt(-2.0 * log(uniform(p))) * cos(2.0 * M_PI * uniform(p));
}

static int16_t counts(double value, double per_count)
{
    double c = round(value / per_count);
    return (int16_t)(c > 32767 ? 32767 : c < -32768 ? -32768 : c);
}

static void put_be(uint8_t *b, int16_t v)
{
    b[0] = (uint8_t)((uint16_t)v >> 8);
    b[1] = (uint8_t)((uint16_t)v & 0xFF);
}

/* Samples the motion now into the 14 data registers. */
static void take_snapshot(mpu6050_part *p)
{
    memset(p->snapshot, 0, sizeof p->snapshot);
    if (p->regs[REG_PWR_MGMT_1] & 0x40) {
        return; /* asleep: the chip does not sample */
    }
    static const double lsb_per_dps[4] = {131.0, 65.5, 32.8, 16.4};
    static const double lsb_per_g[4] = {16384.0, 8192.0, 4096.0, 2048.0};
    double gyro_unit = (M_PI / 180.0) / lsb_per_dps[(p->regs[REG_GYRO_CONFIG] >> 3) & 3];
    double accel_unit = MOTION_G / lsb_per_g[(p->regs[REG_ACCEL_CONFIG] >> 3) & 3];
    double t = (double)p->avr->cycle / (double)p->avr->frequency;
    double gyro[3], accel[3];
    motion_measure(p->motion, t, gyro, accel);
    for (int i = 0; i < 3; i++) {
        double a = accel[i] + p->accel_bias[i] + p->accel_noise * gaussian(p);
        double g = gyro[i] + p->gyro_bias[i] + p->gyro_noise * gaussian(p);
        put_be(p->snapshot + 2 * i, counts(a, accel_unit));
        put_be(p->snapshot + 8 + 2 * i, counts(g, gyro_unit));
    }
    put_be(p->snapshot + 6, (int16_t)((25.0 - 36.53) * 340.0)); /* 25 °C */
    p->reads++;
}

static uint8_t read_register(mpu6050_part *p, uint8_t reg)
{
    if (reg >= REG_DATA && reg < REG_DATA + sizeof p->snapshot) {
        return p->snapshot[reg - REG_DATA];
    }
    return p->regs[reg & 0x7F];
}

static void write_register(mpu6050_part *p, uint8_t reg, uint8_t value)
{
    p->writes++;
    if (reg == REG_PWR_MGMT_1 && (value & 0x80)) {
        reset_registers(p); /* DEVICE_RESET clears itself */
        return;
    }
    if (reg != REG_WHO_AM_I) {
        p->regs[reg & 0x7F] = value;
    }
}

static void reply(mpu6050_part *p, uint8_t cond, uint8_t data)
{
    avr_raise_irq(p->to_avr, avr_twi_irq_msg(cond, ADDRESS << 1, data));
}

/* Every bus event from the AVR's TWI master: start (with the address byte), data written,
 * data to read, stop. Answers synchronously, as simavr's TWI expects. */
static void on_twi(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    mpu6050_part *p = param;
    avr_twi_msg_irq_t m;
    m.u.v = value;
    if (m.u.twi.msg & TWI_COND_STOP) {
        p->selected = 0;
    }
    if (m.u.twi.msg & TWI_COND_START) {
        p->selected = (m.u.twi.addr >> 1) == ADDRESS;
        if (p->selected) {
            int reading = m.u.twi.addr & 1;
            p->pointer_next = !reading;
            if (reading && p->pointer == REG_DATA) {
                take_snapshot(p);
            }
            reply(p, TWI_COND_ACK, 1);
        }
        return;
    }
    if (!p->selected) {
        return;
    }
    if (m.u.twi.msg & TWI_COND_WRITE) {
        reply(p, TWI_COND_ACK, 1);
        if (p->pointer_next) {
            p->pointer = m.u.twi.data & 0x7F;
            p->pointer_next = 0;
        } else {
            write_register(p, p->pointer, m.u.twi.data);
            p->pointer = (uint8_t)((p->pointer + 1) & 0x7F);
        }
    } else if (m.u.twi.msg & TWI_COND_READ) {
        uint8_t v = read_register(p, p->pointer);
        p->pointer = (uint8_t)((p->pointer + 1) & 0x7F);
        reply(p, TWI_COND_READ, v);
    }
}

void mpu6050_part_init(mpu6050_part *p, avr_t *avr, const motion *m)
{
    memset(p, 0, sizeof *p);
    p->avr = avr;
    p->motion = m;
    p->rng = 0x9E3779B97F4A7C15ULL;
    reset_registers(p);
    p->to_avr = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT), on_twi,
                            p);
}
