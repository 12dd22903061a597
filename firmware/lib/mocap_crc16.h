/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, not reflected, no final XOR), the checksum
 * of the binary protocol (docs/PROTOCOL.md). On the AVR it is avr-libc's table-free
 * _crc_xmodem_update; on the host a bitwise loop computing the same function. */
#ifndef MOCAP_CRC16_H
#define MOCAP_CRC16_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MOCAP_CRC16_INIT 0xFFFFu

/* Continues `crc` over one byte. */
uint16_t mocap_crc16_update(uint16_t crc, uint8_t byte);

/* CRC of `len` bytes from MOCAP_CRC16_INIT. */
uint16_t mocap_crc16(const uint8_t *data, uint8_t len);

#ifdef __cplusplus
}
#endif

#endif
