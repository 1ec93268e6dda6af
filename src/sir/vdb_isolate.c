/* Untrusted .vdb files are read in a child process (vdb/sirvdb_vdb.h). OpenVDB 10 trusts
 * the sizes and counts in the files it reads: a fuzzer found heap overflows in its blosc
 * reader, and small truncated files that take gigabytes and minutes. No check of ours can
 * stand in front of all of OpenVDB's parser, so the parse runs where it cannot hurt: a
 * fresh process (the sirvdb binary, exec'd, so no thread or lock state is inherited) with
 * a heap limit and a CPU-time limit scaled to the file's size, which hands the level set
 * back through a pipe. A crash, a limit or a hang there is one error line here. */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "clock.h"
#include "error.h"
#include "sirvdb_vdb.h"

/* The child's limits: heap (private writable memory) and CPU time, from the file's size.
 * A legitimate level set expands a few times on reading (blosc, then our arrays). */
#define HELPER_HEAP_BASE (96.0 * 1048576.0)
#define HELPER_HEAP_PER_BYTE 32.0
#define HELPER_CPU_BASE_S 0.5 /* a small file reads in 0.05 s; a parser that spins stops at 1 s */
#define HELPER_CPU_BYTES_PER_S (20.0 * 1048576.0)
/* A read is given up only when its child makes no progress for a stall interval: it
 * neither uses CPU (which the CPU limit bounds) nor wants it, nor is stopped by job
 * control, nor has ended. Wall time alone misjudged starved or suspended readers (a nice'd
 * training run whose process group a benchmark paused with SIGSTOP lost a cache read to
 * it). SIRVDB_VDB_READ_STALL (seconds) overrides the interval. Where /proc cannot tell,
 * the old wall-clock bound stands. */
#define HELPER_STALL_BASE_S 10.0
#define HELPER_STALL_PER_CPU_S 10.0
#define HELPER_WALL_BASE_S 30.0

/* AddressSanitizer maps terabytes of shadow memory at start-up, which a heap limit
 * forbids: a sanitized build (CI) runs its helper without one (the CPU limit stays). */
#if defined(__SANITIZE_ADDRESS__)
#define HELPER_LIMIT_HEAP 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HELPER_LIMIT_HEAP 0
#endif
#endif
#ifndef HELPER_LIMIT_HEAP
#define HELPER_LIMIT_HEAP 1
#endif

extern char **environ; /* what the helper inherits (POSIX; no header declares it in C11) */

static char helper_exe[PATH_MAX];

void sv_vdb_isolate(const char *exe)
{
    helper_exe[0] = 0;
    if (exe && strlen(exe) < sizeof helper_exe) strcpy(helper_exe, exe);
}

/* ---- the child's side: `sirvdb __vdb-helper read|list PATH GRID|MAX HEAP CPU` ---- */

static int write_all(int fd, const void *p, size_t n)
{
    const char *c = p;
    while (n) {
        ssize_t w = write(fd, c, n);
        if (w < 0 && errno == EINTR) continue;
        if (w <= 0) return -1;
        c += w, n -= (size_t)w;
    }
    return 0;
}

/* Limits from the parent, set before the file is opened: heap bytes (0: none) and CPU s. */
static void limit_self(const char *heap, const char *cpu)
{
    struct rlimit rl;
    rl.rlim_cur = rl.rlim_max = (rlim_t)strtod(heap, NULL);
    if (rl.rlim_cur > 0) setrlimit(RLIMIT_DATA, &rl);
    rl.rlim_cur = rl.rlim_max = (rlim_t)strtod(cpu, NULL);
    if (rl.rlim_cur > 0) setrlimit(RLIMIT_CPU, &rl);
    rl.rlim_cur = rl.rlim_max = 0;
    setrlimit(RLIMIT_CORE, &rl);
}

int sv_vdb_helper_main(int argc, char **argv)
{
    if (argc < 3) return 2;
    if (argc >= 6) limit_self(argv[4], argv[5]);
    const char *op = argv[1], *path = argv[2], *grid = argc > 3 && strcmp(argv[3], "-") ? argv[3] : NULL;
    int rc = -1, out = 1;
    if (!strcmp(op, "read")) {
        sv_levelset ls;
        rc = sv_vdb_read_direct(path, grid, &ls);
        if (!rc) {
            uint64_t n = ls.n;
            rc = write_all(out, "L", 1) || write_all(out, &n, sizeof n) || write_all(out, &ls, sizeof ls) ||
                 write_all(out, ls.ijk, 3 * ls.n * sizeof *ls.ijk) || write_all(out, ls.value, ls.n * sizeof *ls.value);
            sv_levelset_free(&ls);
            return rc ? 1 : 0;
        }
    } else if (!strcmp(op, "list")) {
        static sv_vdb_grid_info info[256];
        int max = argc > 3 ? atoi(argv[3]) : 0;
        if (max < 0 || max > 256) max = 256;
        int ng = sv_vdb_list_direct(path, info, max);
        if (ng >= 0) {
            int32_t n = ng;
            return write_all(out, "G", 1) || write_all(out, &n, sizeof n) ||
                           write_all(out, info, (size_t)(ng < max ? ng : max) * sizeof *info)
                       ? 1
                       : 0;
        }
    } else {
        sv_fail("unknown helper operation '%s'", op);
    }
    const char *msg = sv_last_error();
    write_all(out, "E", 1), write_all(out, msg, strlen(msg));
    return 1;
}

/* ---- the parent's side ---- */

/* Whether the child moved since *ticks (its CPU ticks, updated): 1 if it used CPU, is
 * runnable, stopped or ended; 0 if it slept throughout; -1 if /proc cannot tell. */
static int child_moved(pid_t pid, long long *ticks)
{
    char path[64], buf[512];
    snprintf(path, sizeof path, "/proc/%d/stat", (int)pid);
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    const char *p = strrchr(buf, ')'); /* the command name may hold anything */
    char state;
    unsigned long long ut, sy;
    /* after the name: state ppid pgrp session tty tpgid flags minflt cminflt majflt cmajflt utime stime */
    if (!p || sscanf(p + 1, " %c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %llu %llu", &state, &ut, &sy) != 3)
        return -1;
    const long long t = (long long)(ut + sy);
    const int moved = t > *ticks || state == 'R' || state == 'T' || state == 't' || state == 'Z' || state == 'X';
    *ticks = t;
    return moved;
}

/* Runs the helper on path and returns what it wrote (malloc'd, *n bytes, at most max). */
static int run_helper(const char *op, const char *path, const char *arg, size_t max, char **buf, size_t *n)
{
    *buf = NULL, *n = 0;
    struct stat st;
    if (stat(path, &st) != 0) return sv_fail("%s: cannot open: %s", path, strerror(errno));
    double size = (double)st.st_size;
    double heap = HELPER_HEAP_BASE + HELPER_HEAP_PER_BYTE * size;
    /* The CPU limit stops a parser that spins; the stall interval only a child that neither
     * computes nor ends (a reader under `nice` on a busy machine gets a few percent of a
     * core, and a paused one none, but both still move by child_moved's measure). */
    double cpu = HELPER_CPU_BASE_S + size / HELPER_CPU_BYTES_PER_S, wall = HELPER_WALL_BASE_S + 50.0 * cpu;
    double stall = HELPER_STALL_BASE_S + HELPER_STALL_PER_CPU_S * cpu;
    const char *env = getenv("SIRVDB_VDB_READ_STALL");
    if (env && atof(env) > 0) stall = atof(env);
    int fds[2];
    if (pipe(fds) != 0) return sv_fail("%s: cannot start the .vdb reader: %s", path, strerror(errno));
    fflush(stdout), fflush(stderr);
    /* posix_spawn, not fork: a fork copies the page tables of a process that may hold
     * gigabytes (a training run), and every page its other threads then write faults
     * once more; glibc's posix_spawn shares the memory until the exec. The child sets its
     * own limits (argv) before it reads a byte of the file. */
    char heap_s[32], cpu_s[32];
    snprintf(heap_s, sizeof heap_s, "%.0f", HELPER_LIMIT_HEAP ? heap : 0.0);
    snprintf(cpu_s, sizeof cpu_s, "%.0f", ceil(cpu)); /* whole seconds */
    char *args[] = {(char *)"sirvdb", (char *)"__vdb-helper", (char *)op, (char *)path, (char *)arg, heap_s, cpu_s, NULL};
    posix_spawn_file_actions_t fa;
    pid_t pid = -1;
    int err = posix_spawn_file_actions_init(&fa);
    if (!err) {
        err = posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
        if (!err) err = posix_spawn_file_actions_addclose(&fa, fds[0]);
        if (!err && fds[1] != 1) err = posix_spawn_file_actions_addclose(&fa, fds[1]);
        /* OpenVDB's own warnings: the error comes back in the pipe */
        if (!err) err = posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
        if (!err) err = posix_spawn(&pid, helper_exe, &fa, NULL, args, environ);
        posix_spawn_file_actions_destroy(&fa);
    }
    if (err) {
        close(fds[0]), close(fds[1]);
        return sv_fail("%s: cannot run the .vdb reader %s: %s", path, helper_exe, strerror(err));
    }
    close(fds[1]);
    char *b = malloc(65536);
    size_t len = 0, cap = 65536;
    int over = 0, timeout = 0;
    double gave_up = stall; /* seconds the message names */
    const double start = sv_now();
    double deadline = start + stall;
    long long ticks = 0;
    while (b) {
        double left = deadline - sv_now();
        struct pollfd p = {fds[0], POLLIN, 0};
        int r = poll(&p, 1, left > 0 ? (int)(left * 1000.0) + 1 : 0);
        if (r < 0 && errno == EINTR) continue;
        if (r < 0) break;
        if (r == 0) { /* nothing came for a stall interval: has the child moved? */
            const int moved = child_moved(pid, &ticks);
            if (moved > 0 || (moved < 0 && sv_now() - start < wall)) {
                deadline = sv_now() + stall;
                continue;
            }
            timeout = 1, gave_up = moved < 0 ? wall : stall;
            break;
        }
        if (len == cap) {
            if (cap > max) {
                over = 1;
                break;
            }
            char *nb = realloc(b, 2 * cap);
            if (!nb) break;
            b = nb, cap *= 2;
        }
        ssize_t got = read(fds[0], b + len, cap - len);
        if (got < 0 && errno == EINTR) continue;
        if (got <= 0) break;
        len += (size_t)got;
        deadline = sv_now() + stall; /* what it sends is progress too */
    }
    close(fds[0]);
    if (timeout || over) kill(pid, SIGKILL);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    if (!b) return sv_fail("out of memory reading %s", path);
    int rc = 0;
    if (timeout)
        rc = sv_fail("%s: the .vdb reader made no progress for %.3g s (a corrupt or hostile .vdb?)", path, gave_up);
    else if (over)
        rc = sv_fail("%s: the .vdb reader returned more than %zu MiB (corrupt file?)", path, max >> 20);
    else if (WIFSIGNALED(status))
        rc = WTERMSIG(status) == SIGXCPU || WTERMSIG(status) == SIGKILL
                 ? sv_fail("%s: reading it used more than %.0f s of CPU (a corrupt or hostile .vdb?)", path, ceil(cpu))
                 : sv_fail("%s: corrupt .vdb: OpenVDB's reader crashed on it (signal %d)", path, WTERMSIG(status));
    else if (WIFEXITED(status) && WEXITSTATUS(status) == 127 && len == 0)
        rc = sv_fail("%s: cannot run the .vdb reader %s", path, helper_exe);
    else if (len >= 1 && b[0] == 'E') {
        const char *m = b + 1;
        size_t ml = len - 1 < 400 ? len - 1 : 400;
        if (ml >= 9 && strstr(m, "bad_alloc"))
            rc = sv_fail("%s: reading it needs more than the %.0f MiB allowed for a %.0f-byte .vdb (corrupt file?)",
                         path, heap / 1048576.0, size);
        else
            rc = sv_fail("%.*s", (int)ml, m);
    } else if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || len == 0)
        rc = sv_fail("%s: the .vdb reader failed (exit %d)", path, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
    if (rc) {
        free(b);
        return -1;
    }
    *buf = b, *n = len;
    return 0;
}

int sv_vdb_read(const char *path, const char *grid_name, sv_levelset *ls)
{
    if (!helper_exe[0]) return sv_vdb_read_direct(path, grid_name, ls);
    memset(ls, 0, sizeof *ls);
    struct stat st;
    size_t max = stat(path, &st) == 0 ? (size_t)(HELPER_HEAP_BASE + HELPER_HEAP_PER_BYTE * (double)st.st_size) : 0;
    char *b;
    size_t n;
    if (run_helper("read", path, grid_name ? grid_name : "-", max, &b, &n)) return -1;
    uint64_t nv = 0;
    sv_levelset r;
    const size_t head = 1 + sizeof nv + sizeof r;
    if (n >= head && b[0] == 'L') memcpy(&nv, b + 1, sizeof nv);
    if (n < head || b[0] != 'L' || nv > (n - head) / 16 || n != head + 16 * nv) {
        free(b);
        return sv_fail("%s: the .vdb reader returned a malformed answer", path);
    }
    memcpy(&r, b + 1 + sizeof nv, sizeof r);
    r.n = (size_t)nv;
    r.name[sizeof r.name - 1] = 0, r.version[sizeof r.version - 1] = 0;
    r.ijk = malloc((nv ? nv : 1) * 3 * sizeof *r.ijk);
    r.value = malloc((nv ? nv : 1) * sizeof *r.value);
    if (!r.ijk || !r.value) {
        free(r.ijk), free(r.value), free(b);
        return sv_fail("out of memory for %llu voxels", (unsigned long long)nv);
    }
    memcpy(r.ijk, b + head, 12 * nv);
    memcpy(r.value, b + head + 12 * nv, 4 * nv);
    free(b);
    *ls = r;
    return 0;
}

int sv_vdb_list(const char *path, sv_vdb_grid_info *info, int max)
{
    if (!helper_exe[0]) return sv_vdb_list_direct(path, info, max);
    if (max < 0) max = 0;
    if (max > 256) max = 256;
    char arg[16], *b;
    size_t n;
    snprintf(arg, sizeof arg, "%d", max);
    if (run_helper("list", path, arg, (size_t)1 << 20, &b, &n)) return -1;
    int32_t ng = -1;
    if (n >= 5 && b[0] == 'G') memcpy(&ng, b + 1, sizeof ng);
    size_t keep = ng < 0 ? 0 : (size_t)(ng < max ? ng : max);
    if (ng < 0 || n != 5 + keep * sizeof *info) {
        free(b);
        return sv_fail("%s: the .vdb reader returned a malformed answer", path);
    }
    memcpy(info, b + 5, keep * sizeof *info);
    for (size_t i = 0; i < keep; i++) {
        info[i].name[sizeof info[i].name - 1] = 0, info[i].grid_class[sizeof info[i].grid_class - 1] = 0;
        info[i].value_type[sizeof info[i].value_type - 1] = 0, info[i].meta[sizeof info[i].meta - 1] = 0;
    }
    free(b);
    return ng;
}
