/* A simulated MPU-6050 on the AVR's TWI bus: answers at address 0x68 with the registers the
 * firmware uses (WHO_AM_I, PWR_MGMT_1 with reset and sleep, SMPLRT_DIV, CONFIG, GYRO_CONFIG,
 * ACCEL_CONFIG, and the 14 data registers from ACCEL_XOUT_H), big-endian counts at the
 * configured full-scale ranges. Data come from the scripted motion at the simulated time of
 * each burst read (like the chip's shadow registers, one consistent snapshot per read),
 * plus a constant bias and Gaussian noise. The chip's low-pass filter delay is not
 * modelled. */
#ifndef MOCAP_SIM_MPU6050_H
#define MOCAP_SIM_MPU6050_H

#include <stdint.h>

#include "motion.h"
#include "sim_avr.h"

typedef struct {
    avr_t *avr;
    avr_irq_t *to_avr; /* the TWI's input IRQ */
    const motion *motion;
    double gyro_bias[3];  /* rad/s */
    double accel_bias[3]; /* m/s² */
    double gyro_noise;    /* standard deviation, rad/s */
    double accel_noise;   /* standard deviation, m/s² */
    uint8_t regs[128];
    uint8_t snapshot[14];
    uint8_t pointer;
    uint8_t selected;
    uint8_t pointer_next; /* the next written byte sets the register pointer */
    uint64_t rng;
    uint32_t reads;  /* burst reads of the data registers */
    uint32_t writes; /* register writes */
} mpu6050_part;

/* Attaches the part to TWI 0 of `avr`. */
void mpu6050_part_init(mpu6050_part *p, avr_t *avr, const motion *m);

#endif
