/* bevy_mocap sensor firmware: Arduino Pro Mini (ATmega328P, 16 MHz) + MPU-6050 on I2C.
 *
 * A master streams on its HC-05 (hardware serial, 115200 baud) and forwards its slave's
 * output, received over SoftwareSerial (pins 10 RX / 11 TX, 57600 baud), in whole frames or
 * lines. A slave streams to its master on those pins. Nothing is sent until a start byte
 * arrives (host -> master -> slave). Output (config.h): binary raw 6-axis at 200 Hz by
 * default (a slave 100 Hz: SoftwareSerial limits), binary orientation or seed text with
 * on-board Mahony fusion. Offsets from the
 * mocap_calibrate sketch are loaded from EEPROM at boot. Protocols: docs/PROTOCOL.md;
 * wiring and setup: docs/HARDWARE.md. */
#include <Arduino.h>
#include <EEPROM.h>
#include <SoftwareSerial.h>

#include "config.h"
#include "mocap_calib.h"
#include "mocap_frame.h"
#include "mocap_link.h"
#include "mocap_mahony.h"
#include "mocap_text.h"
#include "mpu6050.h"

static SoftwareSerial pair_serial(MOCAP_PAIR_RX_PIN, MOCAP_PAIR_TX_PIN);

static bool is_master;
static uint8_t sensor_id;
static bool imu_ready;
static uint8_t offsets_flag; /* MOCAP_STATUS_OFFSETS_LOADED or 0 */
static int16_t gyro_offset[3], accel_offset[3]; /* at the streaming ranges */
static mocap_link link_state;
static mocap_mahony fusion;
static uint8_t sequence;
static uint32_t next_sample_us, last_sample_us, last_status_ms, last_imu_try_ms;
static uint32_t period_us; /* 1 / rate, by role */
static uint8_t dlpf;        /* the MPU-6050's low-pass setting for that rate */

/* Sends this board's own output: a master on its Bluetooth link, a slave to its master with
 * a pause after every byte. The master receives with SoftwareSerial, whose pin-change
 * interrupt must start within about half a bit (8.7 µs at 57600 baud) of each start bit;
 * right after a byte, the interrupts that waited for the receiver (timer, UART, I2C) run
 * first, and a start bit arriving meanwhile is sampled late. The pause lets them finish. */
static void send(const uint8_t *bytes, uint8_t n)
{
    if (is_master) {
        Serial.write(bytes, n);
        return;
    }
    for (uint8_t i = 0; i < n; i++) {
        pair_serial.write(bytes[i]);
        delayMicroseconds(MOCAP_PAIR_GAP_US);
    }
}

static void load_offsets()
{
    uint8_t record[MOCAP_STORE_LEN];
    for (uint8_t i = 0; i < MOCAP_STORE_LEN; i++) {
        record[i] = EEPROM.read(MOCAP_EEPROM_OFFSETS + i);
    }
    mocap_offsets fine;
    if (mocap_store_unpack(record, &fine) != MOCAP_STORE_OK) {
        return;
    }
    for (uint8_t i = 0; i < 3; i++) {
        gyro_offset[i] = mocap_offset_at_range(fine.gyro[i], MOCAP_GYRO_RANGE, 1);
        accel_offset[i] = mocap_offset_at_range(fine.accel[i], MOCAP_ACCEL_RANGE, 0);
    }
    offsets_flag = MOCAP_STATUS_OFFSETS_LOADED;
}

/* Supply voltage in mV: the 1.1 V bandgap measured against AVcc. */
static uint16_t supply_mv()
{
    ADMUX = _BV(REFS0) | _BV(MUX3) | _BV(MUX2) | _BV(MUX1);
    ADCSRA |= _BV(ADSC);
    while (ADCSRA & _BV(ADSC)) {
    }
    uint16_t adc = ADC;
    return adc ? (uint16_t)(1125300UL / adc) : 0;
}

#if MOCAP_MODE != MOCAP_MODE_TEXT
/* Binary modes only: the text protocol has no status line. */
static void send_status(uint32_t now_us, uint32_t now_ms)
{
    uint16_t mv = supply_mv();
    uint8_t flags = offsets_flag;
    if (mv < MOCAP_BATTERY_LOW_MV) {
        flags |= MOCAP_STATUS_BATTERY_LOW;
    }
    if (is_master && mocap_link_slave_silent(&link_state, now_ms)) {
        flags |= MOCAP_STATUS_SLAVE_SILENT;
    }
    uint8_t wire[MOCAP_FRAME_MAX_WIRE];
    /* A status report is not a sample: it carries the next sample's number. */
    uint8_t n = mocap_frame_status(wire, sensor_id, sequence, now_us, mv, flags);
    send(wire, n);
}
#endif

static void send_sample(uint32_t t_us, const int16_t gyro[3], const int16_t accel[3])
{
#if MOCAP_MODE == MOCAP_MODE_RAW
    uint8_t wire[MOCAP_FRAME_MAX_WIRE];
    uint8_t n = mocap_frame_raw(wire, sensor_id, sequence, t_us, MOCAP_GYRO_RANGE,
                                MOCAP_ACCEL_RANGE, gyro, accel, NULL);
    send(wire, n);
#else
    static const float lsb_per_dps[4] = {131.0f, 65.5f, 32.8f, 16.4f};
    const float rad_per_count = 0.017453293f / lsb_per_dps[MOCAP_GYRO_RANGE];
    float g[3], a[3];
    for (uint8_t i = 0; i < 3; i++) {
        g[i] = gyro[i] * rad_per_count;
        a[i] = accel[i];
    }
    float dt = (uint32_t)(t_us - last_sample_us) * 1e-6f;
    if (!fusion.started || dt <= 0.0f || dt > 0.1f) {
        mocap_mahony_start(&fusion, a);
    } else {
        mocap_mahony_update(&fusion, g, a, dt);
    }
#if MOCAP_MODE == MOCAP_MODE_QUAT
    int16_t q[4];
    for (uint8_t i = 0; i < 4; i++) {
        q[i] = mocap_q14(fusion.q[i]);
    }
    uint8_t wire[MOCAP_FRAME_MAX_WIRE];
    uint8_t n = mocap_frame_orientation(wire, sensor_id, sequence, t_us, q);
    send(wire, n);
#else
    char line[MOCAP_TEXT_MAX_LINE];
    uint8_t n = mocap_text_line(line, sensor_id, fusion.q, MOCAP_TEXT_DECIMALS);
    send((const uint8_t *)line, n);
#endif
#endif
    last_sample_us = t_us;
}

/* Takes the sample that is due, if any. Samples that could not be taken in time are skipped
 * and their sequence numbers spent, so the host counts them as missed. */
static void sample_if_due()
{
    uint32_t now = micros();
    int32_t late = (int32_t)(now - next_sample_us);
    if (late < 0) {
        return;
    }
    if ((uint32_t)late >= period_us) {
        uint32_t skipped = (uint32_t)late / period_us;
        sequence += (uint8_t)skipped;
        next_sample_us += skipped * period_us;
    }
    next_sample_us += period_us;
    int16_t gyro[3], accel[3];
    if (!mpu6050_read(gyro, accel)) {
        sequence++;
        return;
    }
    for (uint8_t i = 0; i < 3; i++) {
        gyro[i] -= gyro_offset[i];
        accel[i] -= accel_offset[i];
    }
    send_sample(now, gyro, accel);
    sequence++;
}

static void forward_slave(uint32_t now_ms)
{
    while (pair_serial.available() > 0) {
        uint8_t n = mocap_link_slave_byte(&link_state, (uint8_t)pair_serial.read(), now_ms);
        if (n) {
            Serial.write(link_state.unit, n);
        }
    }
    if (mocap_link_should_restart_slave(&link_state, now_ms)) {
        pair_serial.write(MOCAP_LINK_START);
    }
}

void setup()
{
    pinMode(MOCAP_ROLE_PIN, INPUT_PULLUP);
    delay(2);
#if MOCAP_ROLE == MOCAP_ROLE_JUMPER
    is_master = digitalRead(MOCAP_ROLE_PIN) == HIGH;
#else
    is_master = MOCAP_ROLE == MOCAP_ROLE_MASTER;
#endif
    sensor_id = MOCAP_SENSOR_ID ? MOCAP_SENSOR_ID : (is_master ? 'm' : 's');
    uint16_t rate = is_master ? MOCAP_RATE_HZ : MOCAP_SLAVE_RATE_HZ;
    period_us = 1000000UL / rate;
    /* Bandwidth below half the rate: DLPF_CFG 2 (~95 Hz) from 200 Hz, 3 (~43 Hz) below. */
    dlpf = rate >= 200 ? 2 : 3;
    Serial.begin(MOCAP_HOST_BAUD);
    pair_serial.begin(MOCAP_PAIR_BAUD);
    load_offsets();
    imu_ready = mpu6050_begin(MOCAP_GYRO_RANGE, MOCAP_ACCEL_RANGE, dlpf);
    last_imu_try_ms = millis();
    mocap_link_init(&link_state, MOCAP_MODE == MOCAP_MODE_TEXT ? MOCAP_LINK_TEXT : MOCAP_LINK_BINARY);
    mocap_mahony_init(&fusion, MOCAP_FUSION_KP, MOCAP_FUSION_KI);
    supply_mv(); /* the first conversion after switching the reference is off */
}

void loop()
{
    uint32_t now_ms = millis();
    if (!link_state.streaming) {
        Stream &upstream = is_master ? (Stream &)Serial : (Stream &)pair_serial;
        if (upstream.available() <= 0) {
            return;
        }
        upstream.read();
        mocap_link_start_byte(&link_state, now_ms);
        if (is_master) {
            pair_serial.write(MOCAP_LINK_START);
        }
        next_sample_us = micros();
        last_status_ms = now_ms - MOCAP_STATUS_PERIOD_MS; /* a status report first */
    }
    if (is_master) {
        forward_slave(now_ms);
    }
    if (!imu_ready) {
        if ((uint32_t)(now_ms - last_imu_try_ms) >= 1000) {
            last_imu_try_ms = now_ms;
            imu_ready = mpu6050_begin(MOCAP_GYRO_RANGE, MOCAP_ACCEL_RANGE, dlpf);
            next_sample_us = micros();
        }
    } else {
        sample_if_due();
    }
#if MOCAP_MODE != MOCAP_MODE_TEXT
    if ((uint32_t)(now_ms - last_status_ms) >= MOCAP_STATUS_PERIOD_MS) {
        last_status_ms = now_ms;
        send_status(micros(), now_ms);
    }
#endif
}
