#include "mocap_text.h"

static uint8_t put_word(char *out, const char *word)
{
    uint8_t n = 0;
    while (word[n]) {
        out[n] = word[n];
        n++;
    }
    return n;
}

uint8_t mocap_text_float(char *out, float value, uint8_t decimals)
{
    if (decimals > MOCAP_TEXT_MAX_DECIMALS) {
        decimals = MOCAP_TEXT_MAX_DECIMALS;
    }
    if (value != value) {
        return put_word(out, "nan");
    }
    if (value > 3.4028235e38f || value < -3.4028235e38f) {
        return put_word(out, "inf");
    }
    /* The limits Arduino's printFloat uses: beyond them the integer part overflows 32 bits. */
    if (value > 4294967040.0f || value < -4294967040.0f) {
        return put_word(out, "ovf");
    }
    uint8_t n = 0;
    if (value < 0.0f) {
        out[n++] = '-';
        value = -value;
    }
    float rounding = 0.5f;
    for (uint8_t i = 0; i < decimals; i++) {
        rounding /= 10.0f;
    }
    value += rounding;
    uint32_t int_part = (uint32_t)value;
    float remainder = value - (float)int_part;
    char digits[10];
    uint8_t d = 0;
    do {
        digits[d++] = (char)('0' + int_part % 10u);
        int_part /= 10u;
    } while (int_part != 0);
    while (d > 0) {
        out[n++] = digits[--d];
    }
    if (decimals > 0) {
        out[n++] = '.';
    }
    for (uint8_t i = 0; i < decimals; i++) {
        remainder *= 10.0f;
        uint8_t digit = (uint8_t)remainder;
        /* remainder < 1 keeps digit <= 9; Arduino would print a larger value in full. */
        out[n++] = (char)('0' + digit);
        remainder -= (float)digit;
    }
    return n;
}

uint8_t mocap_text_line(char *out, uint8_t id, const float q[4], uint8_t decimals)
{
    uint8_t n = 0;
    out[n++] = (char)id;
    for (uint8_t i = 0; i < 4; i++) {
        if (i > 0) {
            out[n++] = ';';
        }
        n = (uint8_t)(n + mocap_text_float(out + n, q[i], decimals));
    }
    out[n++] = '\r';
    out[n++] = '\n';
    return n;
}
