/* Runs the host tests: `host_tests path/to/tests/vectors/wire.txt`. */
#include "check.h"

int check_failures;
const char *wire_vectors_path;

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s tests/vectors/wire.txt\n", argv[0]);
        return 2;
    }
    wire_vectors_path = argv[1];
    int passed = 0, failed = 0;
#define MOCAP_RUN(name)                                                                        \
    do {                                                                                       \
        int before = check_failures;                                                           \
        test_##name();                                                                         \
        if (check_failures == before) {                                                        \
            passed++;                                                                          \
        } else {                                                                               \
            failed++;                                                                          \
            fprintf(stderr, "FAILED %s\n", #name);                                             \
        }                                                                                      \
    } while (0);
    MOCAP_TESTS(MOCAP_RUN)
    printf("firmware: %d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
