/* The sirvdb command line: one function per command, and shared argument helpers.
 * Each command returns the process exit status (0 ok, 1 runtime error, 2 usage error)
 * and prints errors as one line "sirvdb CMD: error: ..." on stderr. */
#ifndef SIRVDB_CLI_H
#define SIRVDB_CLI_H

#include "clock.h"

int cmd_mesh2vdb(int argc, char **argv);
int cmd_vdb2mesh(int argc, char **argv);
int cmd_eval(int argc, char **argv);
int cmd_info(int argc, char **argv);
int cmd_model(int argc, char **argv);
int cmd_devices(int argc, char **argv);
int cmd_compress(int argc, char **argv);
int cmd_decompress(int argc, char **argv);
int cmd_train(int argc, char **argv);

/* Prints "sirvdb CMD: error: <last error>" and returns 1. */
int cli_report(const char *cmd);

/* Keeps freed memory in the process for reuse (glibc; elsewhere nothing): for decoding,
 * which allocates and frees the same large arrays level after level and tile after tile. */
void cli_reuse_freed_memory(void);

/* Prints "sirvdb CMD: error: <formatted>" and returns 2 (bad usage). */
int cli_usage_error(const char *cmd, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Handles an argument no option matched: an unknown "-x" is a usage error, anything
 * else becomes the next of at most max positional arguments. 0, or 2 after the error. */
int cli_positional(const char *cmd, const char *arg, const char **pos, int *npos, int max);

/* 1 if argv[i] is -h or --help. */
int cli_is_help(const char *arg);

/* Parses an integer option value in [lo, hi]; on failure prints a usage error, returns -1. */
int cli_int(const char *cmd, const char *opt, const char *s, long lo, long hi, long *out);

/* Parses a finite floating-point option value in [lo, hi]; as cli_int. */
int cli_double(const char *cmd, const char *opt, const char *s, double lo, double hi, double *out);

/* Parses a byte count with an optional K, M, G or T suffix (powers of 1024), at least
 * 1 MiB; as cli_int. */
int cli_size(const char *cmd, const char *opt, const char *s, size_t *out);


#endif
