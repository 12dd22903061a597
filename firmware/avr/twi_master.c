#include "twi_master.h"

#include <avr/interrupt.h>
#include <avr/io.h>

/* TWSR status codes (prescaler bits masked). */
#define ST_START 0x08
#define ST_REPEATED_START 0x10
#define ST_SLA_W_ACK 0x18
#define ST_DATA_W_ACK 0x28
#define ST_SLA_R_ACK 0x40
#define ST_DATA_R_ACK 0x50
#define ST_DATA_R_NACK 0x58

/* A bus step takes 9 SCL periods (22.5 µs at 400 kHz); give up after about 3 ms. */
#define SPIN_LIMIT 8000u

static volatile uint8_t step_done;

/* The whole interrupt handler: note the completion and mask the interrupt (TWINT stays set
 * until the next step; writing 0 to it changes nothing, so no bus action starts here). */
ISR(TWI_vect)
{
    TWCR = (uint8_t)(TWCR & ~(_BV(TWIE) | _BV(TWINT)));
    step_done = 1;
}

static uint8_t status(void)
{
    return TWSR & 0xF8;
}

/* Starts a bus step with the given control bits and waits for it to complete. */
static uint8_t step(uint8_t control)
{
    step_done = 0;
    TWCR = (uint8_t)(control | _BV(TWINT) | _BV(TWEN) | _BV(TWIE));
    for (uint16_t spin = 0; spin < SPIN_LIMIT; spin++) {
        if (step_done) {
            return TWI_MASTER_OK;
        }
    }
    TWCR = _BV(TWEN); /* give up: mask the interrupt again */
    return TWI_MASTER_TIMEOUT;
}

static void stop(void)
{
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO);
    for (uint16_t spin = 0; spin < SPIN_LIMIT && (TWCR & _BV(TWSTO)); spin++) {
    }
}

void twi_master_begin(uint32_t hz)
{
    PORTC |= _BV(PORTC4) | _BV(PORTC5); /* pull-ups on SDA (A4) and SCL (A5) */
    TWSR = 0;                           /* prescaler 1 */
    TWBR = (uint8_t)(((F_CPU / hz) - 16u) / 2u);
    TWCR = _BV(TWEN);
}

/* Start (or repeated start) and the address byte; `read` selects SLA+R. */
static uint8_t address_device(uint8_t address, uint8_t read)
{
    if (step(_BV(TWSTA))) {
        return TWI_MASTER_TIMEOUT;
    }
    if (status() != ST_START && status() != ST_REPEATED_START) {
        return TWI_MASTER_BUS_ERROR;
    }
    TWDR = (uint8_t)((address << 1) | (read ? 1 : 0));
    if (step(0)) {
        return TWI_MASTER_TIMEOUT;
    }
    uint8_t st = status();
    /* A real chip reports 0x18 after SLA+W; simavr 1.6 reports 0x28 (data ACK). Both mean
     * the device acknowledged (Wire's interrupt handler also treats them alike). */
    int acked = read ? st == ST_SLA_R_ACK : (st == ST_SLA_W_ACK || st == ST_DATA_W_ACK);
    if (!acked) {
        return TWI_MASTER_NACK;
    }
    return TWI_MASTER_OK;
}

static uint8_t send(uint8_t byte)
{
    TWDR = byte;
    if (step(0)) {
        return TWI_MASTER_TIMEOUT;
    }
    return status() == ST_DATA_W_ACK ? TWI_MASTER_OK : TWI_MASTER_NACK;
}

uint8_t twi_master_write(uint8_t address, uint8_t reg, const uint8_t *data, uint8_t n)
{
    uint8_t e = address_device(address, 0);
    if (!e) {
        e = send(reg);
    }
    for (uint8_t i = 0; !e && i < n; i++) {
        e = send(data[i]);
    }
    stop();
    return e;
}

uint8_t twi_master_read(uint8_t address, uint8_t reg, uint8_t *out, uint8_t n)
{
    uint8_t e = address_device(address, 0);
    if (!e) {
        e = send(reg);
    }
    if (!e) {
        e = address_device(address, 1);
    }
    for (uint8_t i = 0; !e && i < n; i++) {
        uint8_t last = i + 1 == n;
        /* ACK every byte but the last, which the master NACKs to end the read. */
        if (step(last ? 0 : _BV(TWEA))) {
            e = TWI_MASTER_TIMEOUT;
        } else if (status() != (last ? ST_DATA_R_NACK : ST_DATA_R_ACK)) {
            e = TWI_MASTER_BUS_ERROR;
        } else {
            out[i] = TWDR;
        }
    }
    stop();
    return e;
}
