/* Seed text protocol (v1): one line per sample, `<id><w>;<x>;<y>;<z>\r\n`, numbers printed
 * exactly as Arduino's Print::print(float, decimals) prints them on an AVR (single-precision
 * arithmetic, round half up by adding 0.5e-decimals, "nan"/"inf"/"ovf"). The host mirror is
 * write_arduino_float in crates/mocap_core/src/protocol/text.rs. */
#ifndef MOCAP_TEXT_H
#define MOCAP_TEXT_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Most decimals the encoders print (more are clamped to this). */
#define MOCAP_TEXT_MAX_DECIMALS 6u
/* Longest number: sign, 10 integer digits, point, decimals. */
#define MOCAP_TEXT_MAX_NUMBER (12u + MOCAP_TEXT_MAX_DECIMALS)
/* Longest line: id, four numbers, three separators, CR LF (78 bytes, under the
 * receivers' 96-byte limit). */
#define MOCAP_TEXT_MAX_LINE (1u + 4u * MOCAP_TEXT_MAX_NUMBER + 3u + 2u)

/* Writes `value` with `decimals` digits after the point (no terminator); returns the length. */
uint8_t mocap_text_float(char *out, float value, uint8_t decimals);

/* Writes one line for sensor `id` with quaternion q = {w, x, y, z} (sensor -> sensor-world)
 * ending in CR LF (no terminator); returns the length. `out` holds MOCAP_TEXT_MAX_LINE. */
uint8_t mocap_text_line(char *out, uint8_t id, const float q[4], uint8_t decimals);

#ifdef __cplusplus
}
#endif

#endif
