/* Error reporting: library functions record one message and return non-zero;
 * the CLI prints it as a single line. The message is per thread. */
#ifndef SIRVDB_ERROR_H
#define SIRVDB_ERROR_H

#ifdef __cplusplus
extern "C" {
#endif

/* Records a printf-style message as the last error and returns -1. */
int sv_fail(const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 1, 2)))
#endif
    ;

/* The last recorded error message ("" if none). */
const char *sv_last_error(void);

#ifdef __cplusplus
}
#endif
#endif
