/* The training data (src/train/train_data.h): the SIR cache is built once and reused, crops
 * are canonical, inside their window and a pure function of the seed, the 48 cube
 * symmetries map the grid onto itself exactly, and bad folders fail clearly.
 * The data folder holds two procedural meshes and the shipped example, so the test needs
 * no corpus.
 * usage: test_train_data EXAMPLE_MESH */
#include <dirent.h>
#include <math.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "check.h"
#include "error.h"
#include "mesh_io.h"
#include "shapes.h"
#include "train_data.h"

static char tmp[256];

static int copy_file(const char *from, const char *to)
{
    FILE *in = fopen(from, "rb"), *out = fopen(to, "wb");
    int ok = in && out;
    char buf[65536];
    size_t n;
    while (ok && (n = fread(buf, 1, sizeof buf, in)) > 0) ok = fwrite(buf, 1, n, out) == n;
    if (in) fclose(in);
    if (out && fclose(out)) ok = 0;
    return ok ? 0 : -1;
}

static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    if (f) fputs(text, f), fclose(f);
}

/* Removes a folder of plain files and folders of plain files. */
static void remove_tree(const char *dir)
{
    DIR *dp = opendir(dir);
    if (!dp) return;
    struct dirent *e;
    while ((e = readdir(dp)) != NULL) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
        char p[1024];
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        struct stat st;
        if (stat(p, &st) == 0 && S_ISDIR(st.st_mode)) remove_tree(p);
        else remove(p);
    }
    closedir(dp);
    rmdir(dir);
}

/* FNV-1a over a crop's coordinates and values. */
static uint64_t crop_hash(const sv_sparse *c)
{
    uint64_t h = 1469598103934665603ULL;
    const unsigned char *p = (const unsigned char *)c->coords;
    for (size_t i = 0; i < 3 * c->n * sizeof *c->coords; i++) h = (h ^ p[i]) * 1099511628211ULL;
    p = (const unsigned char *)c->feats;
    for (size_t i = 0; i < c->n * sizeof *c->feats; i++) h = (h ^ p[i]) * 1099511628211ULL;
    return h ^ c->n;
}

static int lex_less(const int32_t *a, const int32_t *b)
{
    for (int k = 0; k < 3; k++)
        if (a[k] != b[k]) return a[k] < b[k];
    return 0;
}

/* Index of p in a canonical crop, or -1. */
static long find(const sv_sparse *c, const int32_t p[3])
{
    size_t lo = 0, hi = c->n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (lex_less(&c->coords[3 * mid], p)) lo = mid + 1;
        else hi = mid;
    }
    if (lo < c->n && !memcmp(&c->coords[3 * lo], p, 3 * sizeof *p)) return (long)lo;
    return -1;
}

static const int res_set[2] = {64, 96};
#define NSAMPLES 16

/* Draws NSAMPLES crops and checks each one's shape; hashes go to h. */
static void sample_run(sv_dataset *d, const sv_td_opts *o, uint64_t seed, uint64_t *h)
{
    for (int s = 0; s < NSAMPLES; s++) {
        sv_sparse c;
        sv_crop_info ci;
        int rc = sv_dataset_sample(d, res_set, 2, sv_td_hash(seed, (uint64_t)s), &c, &ci);
        CHECK(rc == 0, "sample %d: %s", s, sv_last_error());
        if (rc) {
            h[s] = 0;
            continue;
        }
        h[s] = crop_hash(&c);
        CHECK(c.c == 1, "channels %d", c.c);
        CHECK(c.n >= o->min_voxels && c.n <= o->max_voxels, "sample %d: %zu voxels", s, c.n);
        CHECK(ci.res == 64 || ci.res == 96, "K %d", ci.res);
        CHECK(ci.window >= 4 && ci.window <= o->win_max && ci.window % 4 == 0, "window %d", ci.window);
        CHECK(ci.sym >= 0 && ci.sym < SV_TD_SYMMETRIES, "sym %d", ci.sym);
        int bad_order = 0, bad_range = 0, bad_t = 0;
        for (int a = 0; a < 3; a++) {
            CHECK(ci.offset[a] % 4 == 0 && ci.offset[a] >= 0 && ci.offset[a] < 32, "offset %d", ci.offset[a]);
            CHECK(ci.lo[a] % 4 == 0 && ci.lo[a] >= 0 && ci.lo[a] + ci.window <= ci.res, "corner %d", ci.lo[a]);
        }
        for (size_t i = 0; i < c.n; i++) {
            const int32_t *p = &c.coords[3 * i];
            if (i && !lex_less(p - 3, p)) bad_order++;
            for (int a = 0; a < 3; a++)
                if (p[a] - ci.offset[a] < 0 || p[a] - ci.offset[a] >= ci.window) bad_range++;
            if (!(c.feats[i] >= -1.0f && c.feats[i] <= 1.0f)) bad_t++;
        }
        CHECK(!bad_order, "sample %d: %d voxels out of canonical order", s, bad_order);
        CHECK(!bad_range, "sample %d: %d coordinates outside the window", s, bad_range);
        CHECK(!bad_t, "sample %d: %d values outside [-1, 1]", s, bad_t);
        sv_sparse_free(&c);
    }
}

/* mtime sum of the cache files, and their count. */
static unsigned long long cache_stamp(const char *dir, int *count)
{
    unsigned long long sum = 0;
    *count = 0;
    DIR *dp = opendir(dir);
    if (!dp) return -1;
    struct dirent *e;
    while ((e = readdir(dp)) != NULL) {
        size_t l = strlen(e->d_name);
        if (l < 4 || strcmp(e->d_name + l - 4, ".sir")) continue;
        char p[1024];
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        struct stat st;
        /* a fingerprint, so wrapping is fine: summed unsigned (signed overflow is UB) */
        if (stat(p, &st) == 0) sum += (unsigned long long)st.st_mtim.tv_sec * 1000000000ULL + (unsigned long long)st.st_mtim.tv_nsec;
        (*count)++;
    }
    closedir(dp);
    return sum;
}

/* The cache's packed SIRs: a real SIR packs and unpacks to itself; a buffer cut short or
 * grown, a count too large, an index past the grid, a distance that is not finite, a K out
 * of range and a bad band are each refused, and unsorted voxels are not packed. */
static void test_pack(const sv_sir *sir)
{
    uint8_t *b;
    size_t n;
    sv_sir u;
    CHECK(sv_sir_pack(sir, &b, &n) == 0 && n >= 52 + 5 * sir->n && n < 52 + 8 * sir->n, "pack: %zu bytes for %zu voxels (%s)",
          n, sir->n, sv_last_error());
    CHECK(sv_sir_unpack(b, n, &u) == 0, "unpack: %s", sv_last_error());
    CHECK(u.n == sir->n && u.res == sir->res && u.band == sir->band && u.norm.scale == sir->norm.scale &&
              !memcmp(u.ijk, sir->ijk, 12 * u.n) && !memcmp(u.dist, sir->dist, 4 * u.n),
          "unpacked SIR differs");
    sv_sir_free(&u);
    uint8_t *m = malloc(n + 1);
    for (int k = 0; k < 6 && m; k++) {
        size_t len = n;
        memcpy(m, b, n);
        if (k == 0) len = n - 1;                                         /* cut short */
        if (k == 1) m[n] = 0, len = n + 1;                               /* a byte too many */
        if (k == 2) memcpy(m + 44, &(uint64_t){sir->n + 1}, 8);          /* one voxel more */
        if (k == 3) memcpy(m + 52 + 8, &(float){NAN}, 4);                /* distance 2 */
        if (k == 4) memcpy(m, &(uint32_t){15}, 4);                       /* K below the minimum */
        if (k == 5) memcpy(m + 4, &(double){-1.0}, 8);                   /* band */
        CHECK(sv_sir_unpack(m, len, &u) != 0 && u.ijk == NULL, "mutation %d accepted", k);
    }
    free(m);
    free(b);
    sv_sir t = *sir; /* the same voxels but the last, moved past the grid's last point */
    t.ijk = malloc(12 * t.n);
    if (!t.ijk) return;
    memcpy(t.ijk, sir->ijk, 12 * t.n);
    int32_t *last = t.ijk + 3 * (t.n - 1);
    last[0] = last[1] = t.res - 1, last[2] = t.res;
    CHECK(sv_sir_pack(&t, &b, &n) == 0, "pack: %s", sv_last_error());
    CHECK(sv_sir_unpack(b, n, &u) != 0, "an index past the grid accepted");
    free(b);
    memcpy(last, t.ijk, 12); /* the last voxel = the first: not sorted */
    CHECK(sv_sir_pack(&t, &b, &n) != 0, "unsorted voxels packed");
    free(t.ijk);
}

/* Every symmetry is a bijection of the grid, all 48 differ, and one (checked against
 * its formula written out by hand) maps the whole-grid crop exactly onto the other. */
static void test_symmetries(sv_dataset *d)
{
    int32_t seen[SV_TD_SYMMETRIES][3];
    for (int s = 0; s < SV_TD_SYMMETRIES; s++) {
        const int32_t p[3] = {1, 2, 3};
        sv_td_symmetry(s, 64, p, seen[s]);
        for (int r = 0; r < s; r++) CHECK(memcmp(seen[r], seen[s], sizeof seen[s]), "symmetries %d and %d agree", r, s);
    }
    const sv_sir *sir;
    if (sv_dataset_sir(d, 0, 64, &sir)) {
        CHECK(0, "sir: %s", sv_last_error());
        return;
    }
    const int32_t lo[3] = {0, 0, 0}, off[3] = {0, 0, 0};
    sv_sparse id, c;
    CHECK(sv_td_crop(sir, lo, 64, 0, off, &id) == 0, "crop: %s", sv_last_error());
    CHECK(id.n == sir->n, "the whole-grid crop has %zu of %zu voxels", id.n, sir->n);
    for (int s = 0; s < SV_TD_SYMMETRIES; s++) {
        if (sv_td_crop(sir, lo, 64, s, off, &c)) {
            CHECK(0, "crop sym %d: %s", s, sv_last_error());
            continue;
        }
        CHECK(c.n == id.n, "sym %d: %zu voxels, not %zu", s, c.n, id.n);
        if (s == 37) { /* permutation 4 = (z, x, y), then flips of axes 0 and 2 (37 % 8 = 5) */
            int bad = 0;
            for (size_t i = 0; i < id.n; i++) {
                const int32_t *p = &id.coords[3 * i];
                int32_t q[3] = {63 - p[2], p[0], 63 - p[1]};
                long j = find(&c, q);
                if (j < 0 || c.feats[j] != id.feats[i]) bad++;
            }
            CHECK(bad == 0, "sym 37: %d voxels not mapped exactly", bad);
        }
        sv_sparse_free(&c);
    }
    sv_sparse_free(&id);
}

static void expect_open_error(const char *dir, const sv_td_opts *o, const char *needle)
{
    sv_dataset *d = NULL;
    int rc = sv_dataset_open(&d, dir, o);
    CHECK(rc != 0 && d == NULL, "%s: opened", dir);
    CHECK(strstr(sv_last_error(), needle) != NULL, "%s: error '%s' lacks '%s'", dir, sv_last_error(), needle);
    sv_dataset_free(d);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_train_data EXAMPLE_MESH\n");
        return 2;
    }
    snprintf(tmp, sizeof tmp, "/tmp/sv_train_data_XXXXXX");
    if (!mkdtemp(tmp)) return perror("mkdtemp"), 1;
    char data[300], cache[300], p[1024];
    snprintf(data, sizeof data, "%s/data", tmp);
    snprintf(cache, sizeof cache, "%s/cache", tmp);
    mkdir(data, 0777);
    int copied = 0;
    sv_mesh shape;
    if (shape_torus(&shape, 0.6, 0.25, 48, 24) == 0) {
        snprintf(p, sizeof p, "%s/a_torus.ply", data);
        copied += sv_mesh_write(p, &shape) == 0;
        sv_mesh_free(&shape);
    }
    if (shape_sphere(&shape, 0.8, 48, 24, 2.0) == 0) {
        snprintf(p, sizeof p, "%s/b_sphere.ply", data);
        copied += sv_mesh_write(p, &shape) == 0;
        sv_mesh_free(&shape);
    }
    snprintf(p, sizeof p, "%s/zz_homer.ply", data);
    copied += copy_file(argv[1], p) == 0;
    CHECK(copied == 3, "copied %d meshes", copied);
    snprintf(p, sizeof p, "%s/README.txt", data);
    write_text(p, "not a mesh\n"); /* ignored */

    sv_td_opts o;
    sv_td_defaults(&o);
    o.cache_dir = cache;
    o.win_min = 32, o.win_max = 48, o.min_voxels = 500, o.max_voxels = 20000, o.lru = 2;

    /* first run builds the cache lazily */
    sv_dataset *d;
    uint64_t h1[NSAMPLES], h2[NSAMPLES], h3[NSAMPLES];
    CHECK(sv_dataset_open(&d, data, &o) == 0, "open: %s", sv_last_error());
    CHECK(sv_dataset_count(d) == 3, "%zu meshes", sv_dataset_count(d));
    CHECK(strstr(sv_dataset_path(d, 0), "a_torus") && strstr(sv_dataset_path(d, 2), "zz_homer"),
          "mesh order: %s, ..., %s", sv_dataset_path(d, 0), sv_dataset_path(d, 2));
    CHECK(sv_dataset_builds(d) == 0, "built before use");
    sample_run(d, &o, 7, h1);
    size_t built = sv_dataset_builds(d);
    CHECK(built >= 1 && built <= 6, "%zu builds", built);
    int nfiles;
    unsigned long long stamp = cache_stamp(cache, &nfiles);
    CHECK((size_t)nfiles == built, "%d cache files for %zu builds", nfiles, built);
    test_symmetries(d);
    sv_dataset_free(d);

    /* second run: nothing rebuilt, the same crops */
    CHECK(sv_dataset_open(&d, data, &o) == 0, "reopen: %s", sv_last_error());
    sample_run(d, &o, 7, h2);
    CHECK(sv_dataset_builds(d) == 0, "second run rebuilt %zu SIRs", sv_dataset_builds(d));
    int nfiles2;
    CHECK(cache_stamp(cache, &nfiles2) == stamp && nfiles2 == nfiles, "cache files changed");
    CHECK(!memcmp(h1, h2, sizeof h1), "the same seed gave different crops");
    sample_run(d, &o, 8, h3);
    int same = 0;
    for (int s = 0; s < NSAMPLES; s++) same += h3[s] == h1[s];
    CHECK(same < NSAMPLES / 2, "%d of %d crops equal under another seed", same, NSAMPLES);

    /* the cache is keyed by content: a mesh copied anew (a later date, the same bytes)
     * keeps its entry, a corrupt entry is rebuilt, an edited mesh gets a new one */
    char c0[1024], c1[1024];
    CHECK(sv_dataset_cache_path(d, 0, 64, c0, sizeof c0) == 0, "cache path: %s", sv_last_error());
    const sv_sir *sir;
    sv_dataset_free(d);
    snprintf(p, sizeof p, "%s/a_torus.ply", data);
    struct timespec later[2] = {{2000000000, 0}, {2000000000, 0}};
    CHECK(utimensat(AT_FDCWD, p, later, 0) == 0, "utimensat %s", p);
    CHECK(sv_dataset_open(&d, data, &o) == 0, "reopen: %s", sv_last_error());
    CHECK(sv_dataset_sir(d, 0, 64, &sir) == 0 && sir->n > 0, "touched: %s", sv_last_error());
    if (sir->n > 2) test_pack(sir);
    CHECK(sv_dataset_builds(d) == 0, "a touched mesh was rebuilt (%zu builds)", sv_dataset_builds(d));
    size_t n0 = sir->n;
    sv_dataset_free(d);
    write_text(c0, "garbage");
    CHECK(sv_dataset_open(&d, data, &o) == 0, "reopen: %s", sv_last_error());
    CHECK(sv_dataset_sir(d, 0, 64, &sir) == 0 && sir->n == n0, "corrupt: %s", sv_last_error());
    CHECK(sv_dataset_builds(d) == 1, "corrupt cache: %zu builds", sv_dataset_builds(d));
    sv_dataset_free(d);
    if (shape_torus(&shape, 0.6, 0.3, 48, 24) == 0) {
        CHECK(sv_mesh_write(p, &shape) == 0, "rewrite %s: %s", p, sv_last_error());
        sv_mesh_free(&shape);
    }
    CHECK(sv_dataset_open(&d, data, &o) == 0, "reopen: %s", sv_last_error());
    CHECK(sv_dataset_cache_path(d, 0, 64, c1, sizeof c1) == 0 && strcmp(c0, c1) != 0,
          "an edited mesh keeps its cache file %s", c0);
    CHECK(sv_dataset_sir(d, 0, 64, &sir) == 0 && sir->n != n0, "edited: %s", sv_last_error());
    CHECK(sv_dataset_builds(d) == 1, "edited mesh: %zu builds", sv_dataset_builds(d));
    sv_dataset_free(d);

    /* a mesh of the same name in another folder shares the entry when its bytes are the
     * same, and gets its own when they differ */
    char data2[300], c2[1024];
    snprintf(data2, sizeof data2, "%s/data2", tmp);
    mkdir(data2, 0777);
    snprintf(p, sizeof p, "%s/zz_homer.ply", data2);
    CHECK(copy_file(argv[1], p) == 0, "copy to %s", p);
    snprintf(p, sizeof p, "%s/a_torus.ply", data2); /* data's name, its first bytes */
    if (shape_torus(&shape, 0.6, 0.25, 48, 24) == 0) {
        CHECK(sv_mesh_write(p, &shape) == 0, "write %s: %s", p, sv_last_error());
        sv_mesh_free(&shape);
    }
    CHECK(sv_dataset_open(&d, data, &o) == 0, "reopen: %s", sv_last_error());
    sv_dataset_cache_path(d, 2, 64, c0, sizeof c0);
    sv_dataset_free(d);
    CHECK(sv_dataset_open(&d, data2, &o) == 0, "open data2: %s", sv_last_error());
    sv_dataset_cache_path(d, 1, 64, c2, sizeof c2);
    CHECK(strcmp(c0, c2) == 0, "two copies of homer: cache files %s and %s", c0, c2);
    CHECK(sv_dataset_sir(d, 1, 64, &sir) == 0 && sv_dataset_builds(d) == 0, "copy rebuilt: %s", sv_last_error());
    CHECK(sv_dataset_cache_path(d, 0, 64, c2, sizeof c2) == 0 && strcmp(c1, c2) != 0, "two a_torus.ply share %s", c2);
    sv_dataset_free(d);

    /* min-count retries: every crop meets a high minimum, some only after a retry */
    sv_td_opts hi = o;
    hi.min_voxels = 5000;
    CHECK(sv_dataset_open(&d, data, &hi) == 0, "open: %s", sv_last_error());
    int retried = 0;
    for (int s = 0; s < NSAMPLES; s++) {
        sv_sparse c;
        sv_crop_info ci;
        if (sv_dataset_sample(d, res_set, 2, sv_td_hash(3, (uint64_t)s), &c, &ci)) {
            CHECK(0, "high minimum: %s", sv_last_error());
            continue;
        }
        CHECK(c.n >= 5000, "%zu voxels", c.n);
        retried += ci.tries > 1;
        sv_sparse_free(&c);
    }
    CHECK(retried > 0, "no crop needed a retry");
    sv_dataset_free(d);
    /* an unreachable minimum fails clearly; a low maximum shrinks the window */
    hi.min_voxels = 10000000, hi.max_voxels = 10000000, hi.max_tries = 8;
    CHECK(sv_dataset_open(&d, data, &hi) == 0, "open: %s", sv_last_error());
    sv_sparse c;
    CHECK(sv_dataset_sample(d, res_set, 2, 1, &c, NULL) != 0 && strstr(sv_last_error(), "no crop with"),
          "unreachable minimum: '%s'", sv_last_error());
    sv_dataset_free(d);
    hi = o;
    hi.min_voxels = 100, hi.max_voxels = 1500;
    CHECK(sv_dataset_open(&d, data, &hi) == 0, "open: %s", sv_last_error());
    int shrunk = 0;
    for (int s = 0; s < NSAMPLES; s++) {
        sv_crop_info ci;
        if (sv_dataset_sample(d, res_set, 2, sv_td_hash(5, (uint64_t)s), &c, &ci)) {
            CHECK(0, "low maximum: %s", sv_last_error());
            continue;
        }
        CHECK(c.n <= 1500, "%zu voxels over the cap", c.n);
        shrunk += ci.window < 32;
        sv_sparse_free(&c);
    }
    CHECK(shrunk > 0, "no window shrank under a low cap");
    sv_dataset_free(d);

    /* bad folders */
    char empty[300], nomesh[300], badmesh[300];
    snprintf(empty, sizeof empty, "%s/empty", tmp);
    snprintf(nomesh, sizeof nomesh, "%s/nomesh", tmp);
    snprintf(badmesh, sizeof badmesh, "%s/badmesh", tmp);
    mkdir(empty, 0777), mkdir(nomesh, 0777), mkdir(badmesh, 0777);
    snprintf(p, sizeof p, "%s/notes.txt", nomesh);
    write_text(p, "hello\n");
    snprintf(p, sizeof p, "%s/broken.ply", badmesh);
    write_text(p, "this is not a ply file\n");
    expect_open_error(empty, &o, "no mesh files");
    expect_open_error(nomesh, &o, "no mesh files");
    snprintf(p, sizeof p, "%s/missing", tmp);
    expect_open_error(p, &o, "cannot read the mesh folder");
    sv_td_opts nc = o;
    nc.cache_dir = NULL;
    expect_open_error(data, &nc, "no cache folder");
    nc.cache_dir = p; /* under a missing folder: cannot be created */
    snprintf(p, sizeof p, "%s/missing/cache", tmp);
    expect_open_error(data, &nc, "cannot create the cache folder");
    CHECK(sv_dataset_open(&d, badmesh, &o) == 0, "open: %s", sv_last_error());
    CHECK(sv_dataset_sample(d, res_set, 2, 1, &c, NULL) != 0 && strstr(sv_last_error(), "broken.ply"),
          "broken mesh: '%s'", sv_last_error());
    sv_dataset_free(d);

    remove_tree(tmp);
    return check_result("test_train_data");
}
