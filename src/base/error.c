#include "error.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static _Thread_local char last_error[512];

int sv_fail(const char *fmt, ...)
{
    /* through a copy: callers wrap the last error in a new one (sv_last_error() as an
     * argument), and vsnprintf into its own argument is undefined (it came out empty) */
    char msg[sizeof last_error];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    memcpy(last_error, msg, sizeof msg);
    return -1;
}

const char *sv_last_error(void) { return last_error; }
