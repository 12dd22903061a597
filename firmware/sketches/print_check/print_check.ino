/* Checks on the AVR itself that lib/mocap_text.c prints floats exactly as Arduino's
 * Print::print(float, decimals) does, which is what the thesis' text protocol is: both
 * print the same values (edge cases and a pseudo-random sweep over [-1.5, 1.5], plus a few
 * large ones) with 0-4 decimals, and every difference is reported over the serial port.
 * Run by crates/mocap_ingest/tests/firmware_simavr.rs in the simulator; also runs on a
 * board (115200 baud). Prints `print_check: N values, M mismatches` at the end. */
#include <Arduino.h>

#include "mocap_text.h"

/* A Print that keeps what Arduino's printing code writes. */
class Captured : public Print
{
  public:
    char text[MOCAP_TEXT_MAX_NUMBER + 8];
    uint8_t len = 0;
    size_t write(uint8_t c) override
    {
        if (len < sizeof text) {
            text[len++] = (char)c;
        }
        return 1;
    }
};

static uint32_t rng = 0x12345678UL;

static float next_value()
{
    rng ^= rng << 13;
    rng ^= rng >> 17;
    rng ^= rng << 5;
    return ((int32_t)(rng % 30001UL) - 15000) / 10000.0f;
}

static uint16_t mismatches;

static void check(float v, uint8_t decimals)
{
    Captured arduino;
    arduino.print(v, decimals);
    char ours[MOCAP_TEXT_MAX_NUMBER];
    uint8_t n = mocap_text_float(ours, v, decimals);
    if (n == arduino.len && memcmp(ours, arduino.text, n) == 0) {
        return;
    }
    if (++mismatches <= 10) {
        Serial.print(F("mismatch: Arduino `"));
        Serial.write((const uint8_t *)arduino.text, arduino.len);
        Serial.print(F("`, ours `"));
        Serial.write((const uint8_t *)ours, n);
        Serial.println('`');
    }
}

void setup()
{
    Serial.begin(115200);
    static const float edges[] = {0.0f,    -0.0f,   1.0f,     -1.0f,     0.005f,   -0.005f,
                                  0.125f,  0.995f,  -0.995f,  0.9999f,   1.999f,   0.7071068f,
                                  123.456f, 65535.5f, 4294967040.0f, 5e9f, -5e9f};
    uint16_t count = 0;
    for (uint8_t d = 0; d <= 4; d++) {
        for (uint8_t i = 0; i < sizeof edges / sizeof edges[0]; i++) {
            check(edges[i], d);
            count++;
        }
        check(NAN, d);
        check(INFINITY, d);
        check(-INFINITY, d);
        count += 3;
    }
    for (uint16_t i = 0; i < 2000; i++) {
        float v = next_value();
        for (uint8_t d = 0; d <= 4; d++) {
            check(v, d);
            count++;
        }
    }
    Serial.print(F("print_check: "));
    Serial.print(count);
    Serial.print(F(" values, "));
    Serial.print(mismatches);
    Serial.println(F(" mismatches"));
}

void loop()
{
}
