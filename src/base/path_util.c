#include "path_util.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include "error.h"

int sv_path_has_ext(const char *path, const char *ext)
{
    size_t lp = strlen(path), le = strlen(ext);
    return lp > le && strcasecmp(path + lp - le, ext) == 0;
}

int sv_output_ok(const char *path)
{
    struct stat st;
    if (lstat(path, &st) == 0 && !S_ISREG(st.st_mode))
        return sv_fail("%s: exists and is not a regular file (%s); not replaced", path,
                       S_ISLNK(st.st_mode) ? "a symbolic link" : S_ISDIR(st.st_mode) ? "a folder" : "a special file");
    return 0;
}

int sv_tmp_create(const char *path, char *tmp, size_t n)
{
    if (sv_output_ok(path)) return -1;
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    int dirlen = slash ? (int)(slash - path + 1) : 0;
    int w = snprintf(tmp, n, "%.*s.%.64s.sirvdb-XXXXXX", dirlen, path, base);
    if (w < 0 || (size_t)w >= n) return sv_fail("%s: path too long", path);
    int fd = mkstemp(tmp);
    if (fd < 0) return sv_fail("%s: cannot create: %s", path, strerror(errno));
    /* mkstemp makes it 0600; an output gets the usual permissions (0666 less the umask) */
    mode_t mask = umask(0);
    umask(mask);
    if (fchmod(fd, 0666 & ~mask) != 0) {
        int e = errno;
        close(fd);
        remove(tmp);
        return sv_fail("%s: cannot create: %s", path, strerror(e));
    }
    return fd;
}

int sv_commit_tmp(const char *tmp, const char *path)
{
    if (rename(tmp, path) != 0) {
        int e = errno;
        remove(tmp);
        return sv_fail("%s: cannot write: %s", path, strerror(e));
    }
    return 0;
}

int sv_file_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

long long sv_file_size(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 ? (long long)st.st_size : -1;
}

FILE *sv_tmp_fopen(const char *path, char *tmp, size_t n)
{
    int fd = sv_tmp_create(path, tmp, n);
    if (fd < 0) return NULL;
    FILE *f = fdopen(fd, "wb");
    if (!f) {
        int e = errno;
        close(fd), remove(tmp);
        sv_fail("%s: cannot create: %s", path, strerror(e));
    }
    return f;
}

int sv_write_file(const char *path, const void *buf, size_t n)
{
    char tmp[4096];
    FILE *f = sv_tmp_fopen(path, tmp, sizeof tmp);
    if (!f) return -1;
    size_t wr = n ? fwrite(buf, 1, n, f) : 0;
    int bad = ferror(f) || wr != n;
    if (fclose(f) != 0 || bad) {
        remove(tmp);
        return sv_fail("%s: write failed (disk full?)", path);
    }
    return sv_commit_tmp(tmp, path);
}

int sv_read_stream(FILE *f, const char *name, size_t max, const char *kind, unsigned char **buf, size_t *n)
{
    *buf = NULL, *n = 0;
    unsigned char *b = NULL;
    size_t len = 0, cap = 0;
    for (;;) {
        if (len == cap) {
            if (cap > max) {
                free(b);
                return sv_fail("%s: larger than %zu MiB, too large to be %s", name, max >> 20, kind);
            }
            cap = cap ? 2 * cap : 1 << 16;
            unsigned char *nb = realloc(b, cap);
            if (!nb) {
                free(b);
                return sv_fail("out of memory reading %s", name);
            }
            b = nb;
        }
        size_t got = fread(b + len, 1, cap - len, f);
        len += got;
        if (got == 0) break;
    }
    if (ferror(f) || len > max) {
        free(b);
        return ferror(f) ? sv_fail("%s: read error", name)
                         : sv_fail("%s: larger than %zu MiB, too large to be %s", name, max >> 20, kind);
    }
    *buf = b, *n = len;
    return 0;
}

int sv_read_file(const char *path, size_t max, const char *kind, unsigned char **buf, size_t *n)
{
    *buf = NULL, *n = 0;
    FILE *f = fopen(path, "rb");
    if (!f) return sv_fail("%s: cannot open: %s", path, strerror(errno));
    int rc = sv_read_stream(f, path, max, kind, buf, n);
    fclose(f);
    return rc;
}

int sv_write_stdout(const void *buf, size_t n, const char *kind)
{
    if (isatty(STDOUT_FILENO)) return sv_fail("refusing to write %s to a terminal: redirect it or name a file", kind);
    size_t wr = n ? fwrite(buf, 1, n, stdout) : 0;
    if (wr != n || fflush(stdout) != 0) return sv_fail("stdout: write failed");
    return 0;
}
