// The C tests' one check: counted, and a failing one printed with its place and why, so that a
// run lists every failure and ends with the tally (printed by each test's main).
#ifndef PENPUPPET_TEST_CHECK_H
#define PENPUPPET_TEST_CHECK_H

#include <stdio.h> // printf

static int failures, checks;

#define CHECK(cond, ...)                                                                      \
    do {                                                                                       \
        checks++;                                                                              \
        if (!(cond)) {                                                                         \
            failures++;                                                                        \
            printf("FAIL %s:%d: ", __FILE__, __LINE__);                                        \
            printf(__VA_ARGS__);                                                               \
            printf("\n");                                                                      \
        }                                                                                      \
    } while (0)

#endif
