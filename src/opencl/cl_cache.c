/* The per-user cache of built OpenCL programs (cl_cache.h).
 *
 * A file is the program binary sealed (sealed.h) under magic "SVCLBIN1" and the key,
 * which hashes everything the binary depends on (platform, device, driver version, build
 * options, every source), so a file is never used for another build; a torn or corrupt
 * file is refused, rebuilt from source and written again (atomically: a temporary name,
 * then rename). A cache that cannot be read or written only costs the build. The
 * driver still parses the binary itself: the folder is the user's own (0700). */
#include "cl_cache.h"

#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "checksum.h"
#include "sealed.h"

#define MAGIC "SVCLBIN1"
#define MAX_BINARY ((uint64_t)256 << 20) /* no kernel program of ours is near this */
#define MAX_ENTRIES 16 /* a few builds' programs (forward, backward) on a few devices */

static int last_hit;

int sv_cl_cache_last_hit(void) { return last_hit; }

/* The cache folder into dir (created), or 0 when the cache is off or has no home. */
static int cache_dir(char *dir, size_t cap)
{
    const char *env = getenv("SIRVDB_CL_CACHE");
    int n;
    if (env && (!strcmp(env, "0") || !strcmp(env, "off"))) return 0;
    if (env && *env) {
        n = snprintf(dir, cap, "%s", env);
    } else if (getenv("XDG_CACHE_HOME") && *getenv("XDG_CACHE_HOME")) {
        n = snprintf(dir, cap, "%s/sirvdb/cl", getenv("XDG_CACHE_HOME"));
    } else if (getenv("HOME") && *getenv("HOME")) {
        n = snprintf(dir, cap, "%s/.cache/sirvdb/cl", getenv("HOME"));
    } else {
        return 0;
    }
    if (n <= 0 || (size_t)n >= cap) return 0;
    /* mkdir -p, private to the user */
    for (char *p = dir + 1; *p; p++) {
        if (*p != '/') continue;
        *p = 0;
        if (mkdir(dir, 0700) && errno != EEXIST) return 0;
        *p = '/';
    }
    if (mkdir(dir, 0700) && errno != EEXIST) return 0;
    return 1;
}

static void put_info(uint8_t **buf, size_t *len, size_t *cap, const void *p, size_t n)
{
    if (!*buf) return;
    if (*len + n + 8 > *cap) {
        size_t c = 2 * (*len + n + 8);
        uint8_t *g = realloc(*buf, c);
        if (!g) {
            free(*buf), *buf = NULL;
            return;
        }
        *buf = g, *cap = c;
    }
    uint64_t l = n; /* a length before each part, so parts cannot run together */
    for (int i = 0; i < 8; i++) (*buf)[*len + (size_t)i] = (uint8_t)(l >> (8 * i));
    memcpy(*buf + *len + 8, p, n);
    *len += n + 8;
}

static void put_device_string(uint8_t **buf, size_t *len, size_t *cap, const sv_cl *cl, cl_device_info what)
{
    char s[512] = "";
    clGetDeviceInfo(cl->info.device_id, what, sizeof s - 1, s, NULL);
    put_info(buf, len, cap, s, strlen(s));
}

int sv_cl_cache_key(const sv_cl *cl, const char *const *sources, int n, const char *options, uint8_t key[32])
{
    size_t len = 0, cap = 4096;
    uint8_t *buf = malloc(cap);
    static const char tag[] = "sirvdb OpenCL program cache 1";
    put_info(&buf, &len, &cap, tag, sizeof tag);
    char s[512] = "";
    clGetPlatformInfo(cl->info.platform_id, CL_PLATFORM_VERSION, sizeof s - 1, s, NULL);
    put_info(&buf, &len, &cap, cl->info.platform, strlen(cl->info.platform));
    put_info(&buf, &len, &cap, s, strlen(s));
    put_device_string(&buf, &len, &cap, cl, CL_DEVICE_NAME);
    put_device_string(&buf, &len, &cap, cl, CL_DEVICE_VERSION);
    put_device_string(&buf, &len, &cap, cl, CL_DRIVER_VERSION);
    put_info(&buf, &len, &cap, options ? options : "", options ? strlen(options) : 0);
    for (int i = 0; i < n; i++) put_info(&buf, &len, &cap, sources[i], strlen(sources[i]));
    if (!buf) return -1;
    sv_sha256(buf, len, key);
    free(buf);
    return 0;
}

static int file_name(char *path, size_t cap, const uint8_t key[32])
{
    char dir[4096];
    if (!cache_dir(dir, sizeof dir)) return 0;
    char hex[65];
    for (int i = 0; i < 32; i++) snprintf(hex + 2 * i, 3, "%02x", key[i]);
    int n = snprintf(path, cap, "%s/%s.bin", dir, hex);
    return n > 0 && (size_t)n < cap;
}

int sv_cl_cache_load(const sv_cl *cl, const uint8_t key[32], const char *options, cl_program *out)
{
    *out = NULL;
    last_hit = 0;
    char path[4200];
    if (!file_name(path, sizeof path, key)) return -1;
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    uint8_t *buf = NULL;
    long size = fseek(f, 0, SEEK_END) == 0 ? ftell(f) : -1;
    int ok = size >= SV_SEALED_HEAD && (uint64_t)size <= MAX_BINARY + SV_SEALED_HEAD && fseek(f, 0, SEEK_SET) == 0 &&
             (buf = malloc((size_t)size)) != NULL && fread(buf, 1, (size_t)size, f) == (size_t)size;
    fclose(f);
    const uint8_t *bin = NULL;
    size_t blen = 0;
    if (!ok || sv_sealed_open(buf, (size_t)size, MAGIC, key, MAX_BINARY, &bin, &blen)) {
        free(buf);
        return -1;
    }
    cl_int status = CL_SUCCESS, err;
    cl_program p = clCreateProgramWithBinary(cl->ctx, 1, &cl->info.device_id, &blen, &bin, &status, &err);
    free(buf);
    if (err != CL_SUCCESS || status != CL_SUCCESS) {
        if (err == CL_SUCCESS) clReleaseProgram(p);
        return -1;
    }
    if (clBuildProgram(p, 1, &cl->info.device_id, options ? options : "", NULL, NULL) != CL_SUCCESS) {
        clReleaseProgram(p);
        return -1;
    }
    *out = p;
    last_hit = 1;
    return 0;
}

/* Deletes the least recently written entries of dir beyond MAX_ENTRIES - 1, so a new one
 * keeps the folder at MAX_ENTRIES (each sirvdb version leaves its own). */
static void prune(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d) return;
    for (;;) {
        char oldest[4200] = "", path[4200];
        time_t t_old = 0;
        int n = 0;
        rewinddir(d);
        struct dirent *e;
        struct stat st;
        while ((e = readdir(d))) {
            size_t l = strlen(e->d_name);
            if (l != 68 || strcmp(e->d_name + 64, ".bin")) continue; /* 64 hex digits + .bin */
            snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
            if (stat(path, &st)) continue;
            n++;
            if (!*oldest || st.st_mtime < t_old) t_old = st.st_mtime, snprintf(oldest, sizeof oldest, "%s", path);
        }
        if (n < MAX_ENTRIES || !*oldest || remove(oldest)) break;
    }
    closedir(d);
}

void sv_cl_cache_store(const uint8_t key[32], cl_program p)
{
    char path[4200], tmp[4300];
    if (!file_name(path, sizeof path, key)) return;
    cl_uint nd = 0;
    size_t len = 0;
    if (clGetProgramInfo(p, CL_PROGRAM_NUM_DEVICES, sizeof nd, &nd, NULL) != CL_SUCCESS || nd != 1) return;
    if (clGetProgramInfo(p, CL_PROGRAM_BINARY_SIZES, sizeof len, &len, NULL) != CL_SUCCESS) return;
    if (len == 0 || len > MAX_BINARY) return;
    unsigned char *bin = malloc(len);
    if (!bin) return;
    if (clGetProgramInfo(p, CL_PROGRAM_BINARIES, sizeof bin, &bin, NULL) != CL_SUCCESS) {
        free(bin);
        return;
    }
    uint8_t head[SV_SEALED_HEAD];
    sv_sealed_head(MAGIC, key, bin, len, head);
    snprintf(tmp, sizeof tmp, "%s.%ld.tmp", path, (long)getpid());
    FILE *f = fopen(tmp, "wb");
    int ok = f && fwrite(head, 1, sizeof head, f) == sizeof head && fwrite(bin, 1, len, f) == len;
    if (f && fclose(f)) ok = 0;
    free(bin);
    if (!ok) {
        remove(tmp);
        return;
    }
    char dir[4096];
    if (cache_dir(dir, sizeof dir)) prune(dir);
    if (rename(tmp, path)) remove(tmp);
}
