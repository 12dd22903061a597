/* A blocking I2C (TWI) master for the ATmega328P whose interrupt handler only notes that a
 * bus step completed; the transfer itself runs in the caller. The Arduino Wire library
 * runs its whole state machine in the TWI interrupt, which can delay the SoftwareSerial
 * receiver's pin-change interrupt long enough to misread a bit at 57600 baud (in the
 * simulator about one forwarded slave frame in 1000 on a master sampling at 200 Hz; none
 * with this driver). Here the receiver's interrupt waits at most for a few-instruction
 * handler; the TWI hardware stretches the clock until the caller starts the next step. (Plain polling of TWINT would
 * be simpler, but simavr 1.6 does not clear TWINT when software writes 1 to it.) Register
 * use follows the ATmega328P datasheet, chapter "2-wire Serial Interface". */
#ifndef MOCAP_TWI_MASTER_H
#define MOCAP_TWI_MASTER_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Enables the TWI at `hz` (e.g. 400000) with the internal pull-ups on SDA/SCL. Transfers
 * need interrupts enabled. */
void twi_master_begin(uint32_t hz);

/* Writes `n` bytes to register `reg` of device `address` (7-bit). Returns 0 or an error. */
uint8_t twi_master_write(uint8_t address, uint8_t reg, const uint8_t *data, uint8_t n);

/* Reads `n` (>= 1) bytes from register `reg` on: write the register, repeated start, read.
 * Returns 0 or an error; on error the bus is released with a stop. */
uint8_t twi_master_read(uint8_t address, uint8_t reg, uint8_t *out, uint8_t n);

/* Error codes. */
#define TWI_MASTER_OK 0
#define TWI_MASTER_TIMEOUT 1    /* a bus step did not complete (bus stuck, no device) */
#define TWI_MASTER_NACK 2       /* the device did not acknowledge */
#define TWI_MASTER_BUS_ERROR 3  /* unexpected status (arbitration lost, bus error) */

#ifdef __cplusplus
}
#endif

#endif
