#include "mocap_cobs.h"

uint8_t mocap_cobs_encode(const uint8_t *in, uint8_t len, uint8_t *out)
{
    if (len > MOCAP_COBS_MAX_BODY) {
        return 0;
    }
    /* out[code_at] holds the distance to the next zero (or to the end), counted from itself. */
    uint8_t code_at = 0;
    uint8_t w = 1;
    for (uint8_t r = 0; r < len; r++) {
        if (in[r] == 0) {
            out[code_at] = (uint8_t)(w - code_at);
            code_at = w++;
        } else {
            out[w++] = in[r];
        }
    }
    out[code_at] = (uint8_t)(w - code_at);
    return w;
}
