/* sirvdb: the command-line entry point and the helpers every command shares. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "cli.h"
#include "error.h"
#include "sirvdb_vdb.h"

typedef struct {
    const char *name;
    int (*run)(int argc, char **argv);
    const char *summary;
} command;

static const command commands[] = {
    {"mesh2vdb", cmd_mesh2vdb, "mesh -> narrow-band signed distance field (.vdb level set)"},
    {"vdb2mesh", cmd_vdb2mesh, "level set (.vdb) -> mesh, by sparse marching cubes"},
    {"compress", cmd_compress, "mesh or level set -> compressed file (.sirz)"},
    {"decompress", cmd_decompress, "compressed file (.sirz) -> level set (.vdb) or mesh"},
    {"eval", cmd_eval, "geometric error between two meshes or level sets"},
    {"info", cmd_info, "describe a mesh, .vdb or sirvdb file"},
    {"model", cmd_model, "create an SNC model file (.snc)"},
    {"devices", cmd_devices, "list OpenCL devices and self-test each"},
    {"train", cmd_train, "train an SNC model on a folder of meshes"},
};

static void usage(FILE *f)
{
    fprintf(f, "sirvdb %s - neural compression of 3D surfaces through sparse SDFs\n\n"
               "usage: sirvdb COMMAND [ARGS...]   (sirvdb COMMAND --help for details)\n\ncommands:\n",
            SIRVDB_VERSION);
    for (size_t i = 0; i < sizeof commands / sizeof *commands; i++)
        fprintf(f, "  %-10s %s\n", commands[i].name, commands[i].summary);
}

int main(int argc, char **argv)
{
    /* .vdb files are parsed in a child process running this binary (src/sir/vdb_isolate.c) */
    if (argc >= 2 && strcmp(argv[1], "__vdb-helper") == 0) return sv_vdb_helper_main(argc - 1, argv + 1);
    const char *iso = getenv("SIRVDB_VDB_INPROCESS");
    static char self[4096];
    ssize_t sl = readlink("/proc/self/exe", self, sizeof self - 1);
    if (sl > 0 && !(iso && !strcmp(iso, "1"))) {
        self[sl] = 0;
        sv_vdb_isolate(self);
    }
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    if (cli_is_help(argv[1]) || strcmp(argv[1], "help") == 0) {
        if (argc > 2) {
            char *sub[] = {argv[2], "--help", NULL};
            for (size_t i = 0; i < sizeof commands / sizeof *commands; i++)
                if (strcmp(argv[2], commands[i].name) == 0) return commands[i].run(2, sub);
            fprintf(stderr, "sirvdb: error: no command '%s' (try sirvdb --help)\n", argv[2]);
            return 2;
        }
        usage(stdout);
        return 0;
    }
    if (strcmp(argv[1], "--version") == 0) {
        printf("sirvdb %s\n", SIRVDB_VERSION);
        return 0;
    }
    for (size_t i = 0; i < sizeof commands / sizeof *commands; i++)
        if (strcmp(argv[1], commands[i].name) == 0) return commands[i].run(argc - 1, argv + 1);
    fprintf(stderr, "sirvdb: error: unknown command '%s' (try sirvdb --help)\n", argv[1]);
    return 2;
}

void cli_reuse_freed_memory(void)
{
#ifdef __GLIBC__
    /* By default glibc maps every array over its mmap threshold afresh and unmaps it when
     * freed, so the kernel zeroes its pages again at every level and tile (the helmet's
     * decode at K = 256: 220k page faults, 75k with this; decompress of the helical gear at
     * K = 1024 -17 to -37% at the same peak RSS, benchmarks/NET.md). Not for compress: its
     * SDF and encoder arrays do not repeat, and kept they raised the gear's peak at K = 512
     * from 1.27 to 1.78 GB. */
    mallopt(M_MMAP_THRESHOLD, 1 << 30);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

int cli_report(const char *cmd)
{
    fprintf(stderr, "sirvdb %s: error: %s\n", cmd, sv_last_error());
    return 1;
}

int cli_usage_error(const char *cmd, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "sirvdb %s: error: ", cmd);
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, " (see sirvdb %s --help)\n", cmd);
    va_end(ap);
    return 2;
}

int cli_positional(const char *cmd, const char *arg, const char **pos, int *npos, int max)
{
    if (arg[0] == '-' && arg[1]) return cli_usage_error(cmd, "unknown option '%s'", arg);
    if (*npos >= max) return cli_usage_error(cmd, "too many arguments ('%s')", arg);
    pos[(*npos)++] = arg;
    return 0;
}

int cli_is_help(const char *arg) { return strcmp(arg, "-h") == 0 || strcmp(arg, "--help") == 0; }

int cli_int(const char *cmd, const char *opt, const char *s, long lo, long hi, long *out)
{
    char *end;
    long v = s ? strtol(s, &end, 10) : 0;
    if (!s || end == s || *end || v < lo || v > hi) {
        cli_usage_error(cmd, "%s needs an integer in [%ld, %ld], got '%s'", opt, lo, hi, s ? s : "");
        return -1;
    }
    *out = v;
    return 0;
}

int cli_double(const char *cmd, const char *opt, const char *s, double lo, double hi, double *out)
{
    char *end;
    double v = s ? strtod(s, &end) : 0;
    if (!s || end == s || *end || !isfinite(v) || v < lo || v > hi) {
        cli_usage_error(cmd, "%s needs a number in [%g, %g], got '%s'", opt, lo, hi, s ? s : "");
        return -1;
    }
    *out = v;
    return 0;
}

int cli_size(const char *cmd, const char *opt, const char *s, size_t *out)
{
    char *end;
    double v = s ? strtod(s, &end) : 0;
    double mul = 1.0;
    if (s && end != s && *end && !end[1]) {
        const char *units = "KMGT";
        const char *u = strchr(units, *end == 'k' ? 'K' : *end);
        if (u && *u) mul = (double)(1ull << (10 * (u - units + 1))), end++;
    }
    if (!s || end == s || *end || !isfinite(v) || v * mul < 1048576.0 || v * mul > 1e18) {
        cli_usage_error(cmd, "%s needs a size of at least 1M (bytes, or with K, M, G, T), got '%s'", opt, s ? s : "");
        return -1;
    }
    *out = (size_t)(v * mul);
    return 0;
}

