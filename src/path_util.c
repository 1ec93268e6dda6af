#include "path_util.h"

#include <errno.h>
#include <stdio.h>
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

int sv_tmp_path(const char *path, char *tmp, size_t n)
{
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    int dirlen = slash ? (int)(slash - path + 1) : 0;
    int w = snprintf(tmp, n, "%.*s.sirvdb-tmp-%ld-%s", dirlen, path, (long)getpid(), base);
    if (w < 0 || (size_t)w >= n) return sv_fail("%s: path too long", path);
    return 0;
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
