/* Compile-time settings of the sensor firmware. Override any of them from make, e.g.
 *   make -C firmware SENSOR_DEFINES='-DMOCAP_MODE=MOCAP_MODE_TEXT -DMOCAP_SENSOR_ID=0x61'
 * (see docs/HARDWARE.md). */
#ifndef MOCAP_SENSOR_CONFIG_H
#define MOCAP_SENSOR_CONFIG_H

/* Output modes. */
#define MOCAP_MODE_RAW 0  /* binary v2, raw 6-axis counts, host fusion (the default) */
#define MOCAP_MODE_QUAT 1 /* binary v2, orientation from on-board fusion */
#define MOCAP_MODE_TEXT 2 /* seed text v1, orientation from on-board fusion */

#ifndef MOCAP_MODE
#define MOCAP_MODE MOCAP_MODE_RAW
#endif

/* Samples per second of a master. The text protocol has no timestamps; 100 Hz as in the
 * thesis. */
#ifndef MOCAP_RATE_HZ
#if MOCAP_MODE == MOCAP_MODE_TEXT
#define MOCAP_RATE_HZ 100
#else
#define MOCAP_RATE_HZ 200
#endif
#endif

/* Samples per second of a slave. Its master receives it with SoftwareSerial, whose
 * interrupt holds the master's CPU for a whole byte (174 µs at 57600 baud). Measured in the
 * simulator with a 200 Hz raw master: a 200 Hz raw slave (4600 B/s, ~80 % of the master's
 * CPU) makes the master lose 43 % of its own samples; 150 Hz works but corrupts about one
 * slave frame in 750; 100 Hz ran clean. */
#ifndef MOCAP_SLAVE_RATE_HZ
#define MOCAP_SLAVE_RATE_HZ 100
#endif

/* Role: a jumper from MOCAP_ROLE_PIN to GND makes a board the slave; without it (the pin
 * pulled up internally) it is the master. MOCAP_ROLE_MASTER / _SLAVE fix the role instead. */
#define MOCAP_ROLE_JUMPER 0
#define MOCAP_ROLE_MASTER 1
#define MOCAP_ROLE_SLAVE 2
#ifndef MOCAP_ROLE
#define MOCAP_ROLE MOCAP_ROLE_JUMPER
#endif
#ifndef MOCAP_ROLE_PIN
#define MOCAP_ROLE_PIN 4
#endif

/* Sensor id byte; 0 picks 'm' for a master and 's' for a slave. */
#ifndef MOCAP_SENSOR_ID
#define MOCAP_SENSOR_ID 0
#endif

/* Full-scale ranges as register codes: ±2000 °/s (fast limbs exceed 1000 °/s), ±16 g
 * (feet exceed 8 g in kicks; 2048 counts per g is still 0.5 mg). */
#ifndef MOCAP_GYRO_RANGE
#define MOCAP_GYRO_RANGE 3
#endif
#ifndef MOCAP_ACCEL_RANGE
#define MOCAP_ACCEL_RANGE 3
#endif

/* Digits after the point in text mode (the thesis prints 2). */
#ifndef MOCAP_TEXT_DECIMALS
#define MOCAP_TEXT_DECIMALS 2
#endif

/* Mahony gains for the on-board fusion. */
#ifndef MOCAP_FUSION_KP
#define MOCAP_FUSION_KP 1.0f
#endif
#ifndef MOCAP_FUSION_KI
#define MOCAP_FUSION_KI 0.02f
#endif

/* Links: the HC-05 on the hardware serial port, the slave on SoftwareSerial. */
#define MOCAP_HOST_BAUD 115200
#define MOCAP_PAIR_BAUD 57600
#define MOCAP_PAIR_RX_PIN 10
#define MOCAP_PAIR_TX_PIN 11
/* Pause after every byte a slave sends, µs (see send() in mocap_sensor.ino). */
#ifndef MOCAP_PAIR_GAP_US
#define MOCAP_PAIR_GAP_US 20
#endif

/* Status frames (binary modes) once per second; battery low below this supply voltage. */
#define MOCAP_STATUS_PERIOD_MS 1000
#define MOCAP_BATTERY_LOW_MV 3500

/* Where the calibration sketch stores the offsets. */
#define MOCAP_EEPROM_OFFSETS 0

#if MOCAP_MODE < MOCAP_MODE_RAW || MOCAP_MODE > MOCAP_MODE_TEXT
#error "MOCAP_MODE must be MOCAP_MODE_RAW, MOCAP_MODE_QUAT or MOCAP_MODE_TEXT"
#endif
#if MOCAP_RATE_HZ < 1 || MOCAP_RATE_HZ > 500 || MOCAP_SLAVE_RATE_HZ < 1 || MOCAP_SLAVE_RATE_HZ > 500
#error "MOCAP_RATE_HZ and MOCAP_SLAVE_RATE_HZ must be 1..500"
#endif
#if MOCAP_MODE != MOCAP_MODE_RAW && (MOCAP_RATE_HZ < 100 || MOCAP_SLAVE_RATE_HZ < 100)
#error "on-board fusion needs at least 100 Hz"
#endif
#if MOCAP_GYRO_RANGE < 0 || MOCAP_GYRO_RANGE > 3 || MOCAP_ACCEL_RANGE < 0 || MOCAP_ACCEL_RANGE > 3
#error "range codes are 0..3"
#endif

#endif
