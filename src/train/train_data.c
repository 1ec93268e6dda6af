/* Training data: mesh folder -> cached SIRs -> random symmetric crops (train_data.h). */
#include "train_data.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "checksum.h"
#include "error.h"
#include "mesh_io.h"
#include "path_util.h"
#include "sealed.h"
#include "sdf.h"
#include "sirvdb_vdb.h"
#include "surface.h"

#define MAX_PATH 4096

typedef struct lru_entry {
    size_t mesh;
    int res;
    uint64_t tick; /* last use; 0: empty slot */
    sv_sir sir;
} lru_entry;

struct sv_dataset {
    sv_td_opts o;
    char *cache_dir;
    char **paths; /* sorted */
    char (*key)[17]; /* per mesh: its content's hash in hex, "" until first needed */
    size_t n;
    lru_entry *lru;
    uint64_t tick;
    size_t builds;
};

void sv_td_defaults(sv_td_opts *o)
{
    memset(o, 0, sizeof *o);
    o->band = 1.0;
    o->win_min = 64;
    o->win_max = 96;
    o->min_voxels = 2000;
    o->max_voxels = 150000;
    o->max_tries = 64;
    o->lru = 8;
}

/* ---- random numbers: splitmix64, so a crop is a pure function of its seed ---- */

static uint64_t mix64(uint64_t z)
{
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

uint64_t sv_td_hash(uint64_t seed, uint64_t n)
{
    return mix64(mix64(seed + 0x9e3779b97f4a7c15ULL) ^ (n * 0xd1342543de82ef95ULL + 1));
}

typedef struct rng {
    uint64_t s;
} rng;

static uint64_t rng_next(rng *r)
{
    r->s += 0x9e3779b97f4a7c15ULL;
    return mix64(r->s);
}

/* Uniform in [0, n) (n > 0); the modulo bias is below 2^-40 for any n we use. */
static uint64_t rng_below(rng *r, uint64_t n) { return rng_next(r) % n; }

/* ---- the folder ---- */

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d) memcpy(d, s, n);
    return d;
}

static int is_regular(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

int sv_dataset_open(sv_dataset **out, const char *dir, const sv_td_opts *o)
{
    *out = NULL;
    if (!o->cache_dir || !*o->cache_dir) return sv_fail("training data: no cache folder given");
    if (o->win_min < 4 || o->win_max < o->win_min || o->lru < 1 || o->max_tries < 1 ||
        !(o->band > 0.0) || o->max_voxels < o->min_voxels)
        return sv_fail("training data: invalid crop options");
    DIR *dp = opendir(dir);
    if (!dp) return sv_fail("%s: cannot read the mesh folder: %s", dir, strerror(errno));
    sv_dataset *d = calloc(1, sizeof *d);
    if (!d) {
        closedir(dp);
        return sv_fail("out of memory");
    }
    d->o = *o;
    size_t cap = 0;
    int rc = 0;
    struct dirent *e;
    while (!rc && (e = readdir(dp)) != NULL) {
        if (e->d_name[0] == '.' || !sv_mesh_readable_ext(e->d_name)) continue;
        char path[MAX_PATH];
        if (snprintf(path, sizeof path, "%s/%s", dir, e->d_name) >= (int)sizeof path) continue;
        if (!is_regular(path)) continue;
        if (d->n == cap) {
            cap = cap ? 2 * cap : 64;
            char **p = realloc(d->paths, cap * sizeof *p);
            if (!p) {
                rc = sv_fail("out of memory listing %s", dir);
                break;
            }
            d->paths = p;
        }
        if (!(d->paths[d->n] = dup_str(path))) rc = sv_fail("out of memory listing %s", dir);
        else d->n++;
    }
    closedir(dp);
    if (!rc && d->n == 0) rc = sv_fail("%s: no mesh files (.obj .ply .off .stl) in the folder", dir);
    if (!rc) {
        qsort(d->paths, d->n, sizeof *d->paths, cmp_str);
        d->cache_dir = dup_str(o->cache_dir);
        d->lru = calloc((size_t)o->lru, sizeof *d->lru);
        d->key = calloc(d->n, sizeof *d->key);
        if (!d->cache_dir || !d->lru || !d->key) rc = sv_fail("out of memory");
    }
    if (!rc && mkdir(d->cache_dir, 0777) != 0 && errno != EEXIST)
        rc = sv_fail("%s: cannot create the cache folder: %s", d->cache_dir, strerror(errno));
    struct stat st;
    if (!rc && (stat(d->cache_dir, &st) != 0 || !S_ISDIR(st.st_mode)))
        rc = sv_fail("%s: the cache path is not a folder", d->cache_dir);
    d->o.cache_dir = d->cache_dir;
    if (rc) {
        sv_dataset_free(d);
        return -1;
    }
    *out = d;
    return 0;
}

void sv_dataset_free(sv_dataset *d)
{
    if (!d) return;
    for (size_t i = 0; i < d->n; i++) free(d->paths[i]);
    if (d->lru)
        for (int i = 0; i < d->o.lru; i++) sv_sir_free(&d->lru[i].sir);
    free(d->paths);
    free(d->key);
    free(d->lru);
    free(d->cache_dir);
    free(d);
}

size_t sv_dataset_count(const sv_dataset *d) { return d->n; }

const char *sv_dataset_path(const sv_dataset *d, size_t i) { return i < d->n ? d->paths[i] : NULL; }

size_t sv_dataset_builds(const sv_dataset *d) { return d->builds; }

/* Bumped whenever mesh2vdb's output for a mesh or the file's layout can change, so older
 * caches are not used: 2 since faces are re-oriented consistently before the sign, 3 since
 * the files are packed SIRs (they were .vdb level sets, read by the isolated OpenVDB
 * reader: a process and a parse per step, a quarter of a training run's CPU), 4 since
 * their indices are gap-coded (16 -> 5 bytes a voxel: less to read and to hash). */
#define SIR_CACHE_VERSION 4
#define SIR_CACHE_MAGIC "SVSIRC04"
#define SIR_CACHE_MAX ((size_t)1 << 34)

/* The first 64 bits of the SHA-256 of mesh i's bytes, in hex, computed once. The cache is
 * keyed by content, not by path or date: a copy of the corpus (new dates, another folder)
 * reuses every entry, and an edited mesh gets a new one. */
static const char *mesh_key(sv_dataset *d, size_t i)
{
    if (d->key[i][0]) return d->key[i];
    unsigned char *buf;
    size_t n;
    if (sv_read_file(d->paths[i], (size_t)1 << 34, "a mesh", &buf, &n)) return NULL;
    uint8_t h[32];
    sv_sha256(buf, n, h);
    free(buf);
    for (int b = 0; b < 8; b++) snprintf(d->key[i] + 2 * b, 3, "%02x", h[b]);
    return d->key[i];
}

int sv_dataset_cache_path(sv_dataset *d, size_t i, int res, char *buf, size_t n)
{
    if (i >= d->n) return sv_fail("mesh index %zu out of range", i);
    const char *key = mesh_key(d, i);
    if (!key) return -1;
    const char *base = strrchr(d->paths[i], '/');
    base = base ? base + 1 : d->paths[i];
    /* the name stays in it for people reading the folder (and a.obj is not a.ply) */
    if (snprintf(buf, n, "%s/%s.%s.k%d.b%g.s%d.sir", d->cache_dir, base, key, res, d->o.band,
                 SIR_CACHE_VERSION) >= (int)n)
        return sv_fail("cache path too long for %s", d->paths[i]);
    return 0;
}

/* ---- the cache ---- */

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* A cache file is a sealed blob (sealed.h) whose key is the hash of its own name (mesh
 * content, K, band, version), holding the packed SIR (sv_sir_pack). */
static void cache_key(const char *path, uint8_t key[32])
{
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    sv_sha256((const uint8_t *)base, strlen(base), key);
}

/* Reads a cache file; 0 on success, 1 when it is not what we want (rebuild it). */
static int cache_read(const char *path, int res, double band, sv_sir *out)
{
    unsigned char *buf;
    size_t n, len;
    const uint8_t *payload;
    uint8_t key[32];
    if (sv_read_file(path, SIR_CACHE_MAX, "a SIR cache file", &buf, &n)) return 1;
    cache_key(path, key);
    int r = 1;
    if (sv_sealed_open(buf, n, SIR_CACHE_MAGIC, key, SIR_CACHE_MAX, &payload, &len) == 0 &&
        sv_sir_unpack(payload, len, out) == 0) {
        r = out->res == res && fabs(out->band - band) <= 1e-9 * band ? 0 : 1;
        if (r) sv_sir_free(out);
    }
    free(buf);
    return r;
}

/* Writes s as the cache file path (atomically). */
static int cache_write(const char *path, const sv_sir *s)
{
    uint8_t *payload, key[32];
    size_t len;
    if (sv_sir_pack(s, &payload, &len)) return -1;
    uint8_t *file = malloc(SV_SEALED_HEAD + len);
    if (!file) {
        free(payload);
        return sv_fail("out of memory writing %s", path);
    }
    cache_key(path, key);
    sv_sealed_head(SIR_CACHE_MAGIC, key, payload, len, file);
    memcpy(file + SV_SEALED_HEAD, payload, len);
    free(payload);
    int rc = sv_write_file(path, file, SV_SEALED_HEAD + len);
    free(file);
    return rc;
}

static int cache_build(sv_dataset *d, size_t i, int res, const char *cache)
{
    double t0 = now_s();
    sv_sdf_opts so;
    sv_sdf_defaults(&so);
    so.res = res;
    so.band = d->o.band;
    so.threads = d->o.threads;
    sv_sir s = {0}, kept = {0};
    int rc = sv_surface_to_sir(d->paths[i], &so, &s, NULL);
    if (rc) return sv_fail("%s: %s", d->paths[i], sv_last_error());
    /* what mesh2vdb's .vdb file of it would give back, voxel for voxel (its distances go
     * through world units and floats): training saw these when the cache held .vdb files */
    sv_levelset ls;
    rc = sv_sir_to_levelset(&s, &ls);
    size_t nvox = s.n;
    sv_sir_free(&s);
    if (!rc) {
        int r = sv_levelset_to_sir(&ls, &kept);
        rc = r > 0 ? sv_fail("%s: its level set does not convert back", d->paths[i]) : r;
        sv_levelset_free(&ls);
    }
    if (!rc) rc = cache_write(cache, &kept);
    sv_sir_free(&kept);
    if (rc) return -1;
    d->builds++;
    if (d->o.progress) {
        fprintf(stderr, "cache: %s K=%d: %zu voxels (%.1f s) -> %s\n", d->paths[i], res, nvox,
                now_s() - t0, cache);
        fflush(stderr);
    }
    return 0;
}

/* The cached SIR of (i, res) into out, building it first when needed. */
static int load_sir(sv_dataset *d, size_t i, int res, sv_sir *out)
{
    char cache[MAX_PATH];
    if (sv_dataset_cache_path(d, i, res, cache, sizeof cache)) return -1;
    if (exists(cache) && cache_read(cache, res, d->o.band, out) == 0) return 0;
    if (cache_build(d, i, res, cache)) return -1;
    /* read back what was written, so a fresh build and a later run see the same floats */
    if (cache_read(cache, res, d->o.band, out))
        return sv_fail("the cache file just written does not read back: %s", sv_last_error());
    return 0;
}

int sv_dataset_sir(sv_dataset *d, size_t i, int res, const sv_sir **out)
{
    if (i >= d->n) return sv_fail("mesh index %zu out of range", i);
    if (res < SV_RES_MIN || res > SV_RES_MAX) return sv_fail("resolution %d out of range", res);
    lru_entry *victim = &d->lru[0];
    for (int k = 0; k < d->o.lru; k++) {
        lru_entry *e = &d->lru[k];
        if (e->tick && e->mesh == i && e->res == res) {
            e->tick = ++d->tick;
            *out = &e->sir;
            return 0;
        }
        if (e->tick < victim->tick) victim = e;
    }
    sv_sir_free(&victim->sir);
    victim->tick = 0;
    if (load_sir(d, i, res, &victim->sir)) return -1;
    victim->mesh = i;
    victim->res = res;
    victim->tick = ++d->tick;
    *out = &victim->sir;
    return 0;
}

int sv_dataset_prepare(sv_dataset *d, const int *res, int nres)
{
    for (int r = 0; r < nres; r++)
        for (size_t i = 0; i < d->n; i++) {
            char cache[MAX_PATH];
            if (sv_dataset_cache_path(d, i, res[r], cache, sizeof cache)) return -1;
            if (exists(cache)) continue; /* read and checked when used */
            if (cache_build(d, i, res[r], cache)) return -1;
        }
    return 0;
}

/* ---- crops ---- */

static const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};

void sv_td_symmetry(int sym, int w, const int32_t in[3], int32_t out[3])
{
    const int *p = perms[(sym / 8) % 6];
    for (int a = 0; a < 3; a++) {
        int32_t v = in[p[a]];
        out[a] = (sym >> a & 1) ? w - 1 - v : v;
    }
}

/* First voxel of s with i >= x (s is sorted by i first). */
static size_t lower_i(const sv_sir *s, int32_t x)
{
    size_t lo = 0, hi = s->n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (s->ijk[3 * mid] < x) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

static int inside(const int32_t *p, const int32_t lo[3], int w)
{
    for (int a = 0; a < 3; a++)
        if (p[a] < lo[a] || p[a] >= lo[a] + w) return 0;
    return 1;
}

static size_t window_count(const sv_sir *s, const int32_t lo[3], int w)
{
    size_t c = 0;
    for (size_t v = lower_i(s, lo[0]); v < s->n && s->ijk[3 * v] < lo[0] + w; v++)
        c += (size_t)inside(&s->ijk[3 * v], lo, w);
    return c;
}

int sv_td_crop(const sv_sir *s, const int32_t lo[3], int w, int sym, const int32_t offset[3],
               sv_sparse *out)
{
    memset(out, 0, sizeof *out);
    if (w < 1 || sym < 0 || sym >= SV_TD_SYMMETRIES) return sv_fail("invalid crop window");
    size_t n = window_count(s, lo, w);
    if (sv_sparse_alloc(out, n, 1)) return -1;
    double tau = sv_sir_tau(s->res, s->band);
    size_t k = 0;
    for (size_t v = lower_i(s, lo[0]); v < s->n && s->ijk[3 * v] < lo[0] + w; v++) {
        const int32_t *p = &s->ijk[3 * v];
        if (!inside(p, lo, w)) continue;
        int32_t local[3] = {p[0] - lo[0], p[1] - lo[1], p[2] - lo[2]};
        int32_t *q = &out->coords[3 * k];
        sv_td_symmetry(sym, w, local, q);
        for (int a = 0; a < 3; a++) q[a] += offset[a];
        /* the symmetries move points, not values: inside stays negative */
        double t = s->dist[v] / tau;
        out->feats[k++] = (float)(t < -1.0 ? -1.0 : t > 1.0 ? 1.0 : t);
    }
    if (sv_sparse_sort(out)) {
        sv_sparse_free(out);
        return -1;
    }
    return 0;
}

/* Corner of a window of side w around centre c on a K grid: a multiple of 4 in
 * [0, K - w] (0 when the window is the whole grid). */
static int32_t window_corner(int32_t c, int w, int res)
{
    int32_t lo = c - w / 2, top = res - w;
    if (lo > top) lo = top;
    if (lo < 0) lo = 0;
    return lo & ~(int32_t)3;
}

int sv_dataset_sample(sv_dataset *d, const int *res, int nres, uint64_t seed, sv_sparse *crop,
                      sv_crop_info *info)
{
    memset(crop, 0, sizeof *crop);
    if (nres < 1) return sv_fail("no resolution to sample from");
    rng r = {sv_td_hash(seed, 0x7472616e)};
    const sv_sir *s = NULL;
    sv_crop_info ci = {0};
    size_t best = 0;
    for (int t = 0; t < d->o.max_tries; t++) {
        /* a few windows per mesh, then another mesh: one without enough surface at this
         * K (or at all) cannot stall sampling */
        if (t % 8 == 0) {
            ci.mesh = (size_t)rng_below(&r, d->n);
            ci.res = res[rng_below(&r, (uint64_t)nres)];
            if (sv_dataset_sir(d, ci.mesh, ci.res, &s)) return -1;
        }
        int w = d->o.win_min + (int)rng_below(&r, (uint64_t)(d->o.win_max - d->o.win_min + 1));
        w = w / 4 * 4;
        if (w < 4) w = 4;
        if (w > ci.res) w = ci.res;
        uint64_t pick = rng_below(&r, s->n ? s->n : 1);
        int32_t jit[3];
        for (int a = 0; a < 3; a++) jit[a] = (int32_t)rng_below(&r, (uint64_t)(w / 2 + 1)) - w / 4;
        if (s->n == 0) continue;
        const int32_t *c = &s->ijk[3 * pick];
        size_t cnt;
        for (;;) {
            for (int a = 0; a < 3; a++) ci.lo[a] = window_corner(c[a] + jit[a], w, ci.res);
            cnt = window_count(s, ci.lo, w);
            if (cnt <= d->o.max_voxels || w <= 16) break;
            w -= 8; /* too much surface here for the step time: a smaller window */
        }
        if (cnt > best) best = cnt;
        if (cnt < d->o.min_voxels || cnt > d->o.max_voxels) continue;
        ci.window = w;
        ci.tries = t + 1;
        ci.band = s->n;
        ci.sym = (int)rng_below(&r, SV_TD_SYMMETRIES);
        for (int a = 0; a < 3; a++) ci.offset[a] = 4 * (int32_t)rng_below(&r, 8);
        if (sv_td_crop(s, ci.lo, w, ci.sym, ci.offset, crop)) return -1;
        if (info) *info = ci;
        return 0;
    }
    return sv_fail("no crop with %zu to %zu voxels in %d tries (the largest held %zu); the meshes "
                   "have too little surface at these resolutions",
                   d->o.min_voxels, d->o.max_voxels, d->o.max_tries, best);
}
