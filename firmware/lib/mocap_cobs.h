/* Consistent Overhead Byte Stuffing for the binary protocol's frames: the encoded block
 * contains no 0x00, so 0x00 can delimit frames. Our bodies are shorter than 254 bytes, so
 * the overhead is exactly one byte. */
#ifndef MOCAP_COBS_H
#define MOCAP_COBS_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Longest body mocap_cobs_encode accepts (one code byte covers at most 254 bytes). */
#define MOCAP_COBS_MAX_BODY 253u

/* Writes the COBS encoding of `len` bytes (len <= MOCAP_COBS_MAX_BODY) to `out`, which must
 * hold len + 1 bytes, without the trailing delimiter. Returns len + 1, or 0 if len is too
 * long. `out` must not overlap `in`. */
uint8_t mocap_cobs_encode(const uint8_t *in, uint8_t len, uint8_t *out);

#ifdef __cplusplus
}
#endif

#endif
