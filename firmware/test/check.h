/* A minimal test harness for the firmware's portable code on the host: CHECK records a
 * failure with its location and goes on; main() prints "N passed, M failed". */
#ifndef MOCAP_CHECK_H
#define MOCAP_CHECK_H

#include <stdio.h>

extern int check_failures;

#define CHECK(cond)                                                                            \
    do {                                                                                       \
        if (!(cond)) {                                                                         \
            check_failures++;                                                                  \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);           \
        }                                                                                      \
    } while (0)

#define CHECK_MSG(cond, ...)                                                                   \
    do {                                                                                       \
        if (!(cond)) {                                                                         \
            check_failures++;                                                                  \
            fprintf(stderr, "%s:%d: check failed: %s: ", __FILE__, __LINE__, #cond);           \
            fprintf(stderr, __VA_ARGS__);                                                      \
            fputc('\n', stderr);                                                               \
        }                                                                                      \
    } while (0)

/* Every test, defined in the test_*.c files. */
#define MOCAP_TESTS(X)                                                                         \
    X(crc_check_value)                                                                         \
    X(cobs_known_blocks)                                                                       \
    X(cobs_never_emits_zero)                                                                   \
    X(q14_rounds_and_saturates)                                                                \
    X(text_prints_like_arduino)                                                                \
    X(shared_wire_vectors)                                                                     \
    X(mahony_follows_rotation_about_x)                                                         \
    X(mahony_starts_from_inclination)                                                          \
    X(mahony_corrects_a_wrong_start_and_gyro_bias)                                             \
    X(mahony_skips_bad_samples)                                                                \
    X(calib_converges_on_a_biased_noisy_sensor)                                                \
    X(calib_offsets_convert_between_ranges)                                                    \
    X(store_roundtrips_and_rejects_bad_records)                                                \
    X(link_waits_for_start_then_forwards_whole_frames)                                         \
    X(link_drops_overlong_runs_and_resynchronises)                                             \
    X(link_forwards_text_lines)                                                                \
    X(link_restarts_a_silent_slave)

#define MOCAP_DECLARE(name) void test_##name(void);
MOCAP_TESTS(MOCAP_DECLARE)

/* Path of tests/vectors/wire.txt, set by main from argv[1]. */
extern const char *wire_vectors_path;

#endif
