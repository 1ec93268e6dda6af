/* The assertion macro every test program uses: counts failures, prints where and why,
 * and the program returns check_result() from main. */
#ifndef SIRVDB_TEST_CHECK_H
#define SIRVDB_TEST_CHECK_H

#include <stdio.h>

static int check_failures;

#define CHECK(cond, ...)                                                        \
    do {                                                                        \
        if (!(cond)) {                                                          \
            check_failures++;                                                   \
            printf("FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond);             \
            printf(__VA_ARGS__);                                                \
            printf("\n");                                                       \
            fflush(stdout);                                                     \
        }                                                                       \
    } while (0)

/* Prints the verdict and returns the exit status for main. */
static inline int check_result(const char *name)
{
    if (check_failures) printf("%s: %d check(s) failed\n", name, check_failures);
    else printf("%s: all checks passed\n", name);
    return check_failures ? 1 : 0;
}

#endif
