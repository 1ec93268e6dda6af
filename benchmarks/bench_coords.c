/* Bits per latent point of the coordinate coders, per mesh and K, in one run:
 *   octree  our context-mixing octree coder (src/codec/octree_coder.c), round trip checked
 *   order0  breadth-first octree, 8-bit child masks, one adaptive 256-symbol model
 *   zlib    compress2 level 9 of the sorted int32 triples
 * The latent set of a mesh at K is unique(ijk >> 2) of its SIR (default band).
 * Reference (G-PCC TMC13 v23 on 11 meshes, median bits per point): 1.22 / 0.87 / 0.64 at
 * K = 128 / 256 / 512; order-0 octree 1.80 / 1.73 / 1.71; gzip about 17.
 *
 * usage: bench_coords [--dir DIR] [--k 128,256,512] [--only SUBSTR] [--every N]
 *                     [--cache DIR] [--quick]
 *   --every N  every N-th mesh of the folder (sorted by name)
 *   --cache D  keep the latent sets in D (built once; SIRs at K = 512 are slow)
 *   --quick    K = 128, 256 and every 6th mesh
 *   --reps N   best of N timed round trips (default 3)
 *   --octree-only  skip the baselines (for tuning the coder) */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "clock.h"
#include "error.h"
#include "mesh_io.h"
#include "octree_coder.h"
#include "rangecoder.h"
#include "sdf.h"
#include "sparse.h"

#define MAXK 8
#define GPCC_NOTE "G-PCC (TMC13 v23, 11 meshes): 1.22 / 0.87 / 0.64 at K = 128 / 256 / 512"

/* By parent (coords >> 1) in canonical order, then by the child offset. */
static int cmp_parent(const void *a, const void *b)
{
    const int32_t *p = a, *q = b;
    for (int d = 0; d < 3; d++)
        if (p[d] >> 1 != q[d] >> 1) return p[d] >> 1 < q[d] >> 1 ? -1 : 1;
    for (int d = 0; d < 3; d++)
        if (p[d] != q[d]) return p[d] < q[d] ? -1 : 1;
    return 0;
}

static int cmpstr(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static int cmpdbl(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, size_t n)
{
    if (!n) return 0.0;
    qsort(v, n, sizeof *v, cmpdbl);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* The latent set of a mesh at K: unique(ijk >> 2), sorted. */
static int latents(const sv_mesh *m, int K, int32_t **out, size_t *n)
{
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = K;
    sv_sir sir = {0};
    if (sv_mesh_to_sir(m, &o, &sir, NULL)) return -1;
    int32_t *c = malloc((sir.n ? sir.n : 1) * 3 * sizeof *c);
    if (!c) {
        sv_sir_free(&sir);
        return sv_fail("out of memory");
    }
    for (size_t i = 0; i < 3 * sir.n; i++) c[i] = sir.ijk[i] >> 2;
    qsort(c, sir.n, 3 * sizeof *c, sv_coord_qsort_cmp);
    size_t u = 0;
    for (size_t i = 0; i < sir.n; i++)
        if (u == 0 || sv_coord_cmp(c + 3 * i, c + 3 * (u - 1)) != 0) memmove(c + 3 * u++, c + 3 * i, 12);
    sv_sir_free(&sir);
    *out = c;
    *n = u;
    return 0;
}

static int load_cache(const char *path, int32_t **c, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    uint64_t cnt = 0;
    int ok = fread(&cnt, sizeof cnt, 1, f) == 1 && cnt < ((uint64_t)1 << 31);
    int32_t *p = ok ? malloc((size_t)(cnt ? cnt : 1) * 12) : NULL;
    ok = p && fread(p, 12, (size_t)cnt, f) == (size_t)cnt;
    fclose(f);
    if (!ok) {
        free(p);
        return -1;
    }
    *c = p;
    *n = (size_t)cnt;
    return 0;
}

static void save_cache(const char *path, const int32_t *c, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f) return;
    uint64_t cnt = n;
    fwrite(&cnt, sizeof cnt, 1, f);
    fwrite(c, 12, n, f);
    fclose(f);
}

/* ---- order-0 octree: breadth-first child masks, one adaptive 256-symbol model ---- */

typedef struct freq256 {
    uint32_t cnt[256], total;
    uint16_t cdf[256];
} freq256;

static void freq_build(freq256 *f)
{
    /* total 2^15 with every symbol >= 1: 256 reserved, the rest shared by count */
    uint32_t cum = 0;
    for (int s = 0; s < 256; s++) {
        f->cdf[s] = (uint16_t)cum;
        cum += 1 + (uint32_t)((uint64_t)f->cnt[s] * (32768 - 256) / f->total);
    }
}

static void freq_add(freq256 *f, int s)
{
    f->cnt[s] += 32;
    f->total += 32;
    if (f->total > (1u << 16)) {
        f->total = 0;
        for (int i = 0; i < 256; i++) f->total += f->cnt[i] = (f->cnt[i] + 1) / 2;
    }
}

/* Size in bytes (header of 1 + varint count as ours, then the coded masks). */
static size_t order0_size(const int32_t *pts, size_t n)
{
    if (n == 0) return 2;
    uint32_t all = 0;
    for (size_t i = 0; i < 3 * n; i++) all |= (uint32_t)pts[i];
    int depth = 0;
    while (depth < 31 && (all >> depth)) depth++;
    int32_t *b = malloc(3 * n * sizeof *b);
    freq256 *f = calloc(1, sizeof *f);
    if (!b || !f) {
        free(f);
        return 0;
    }
    for (int s = 0; s < 256; s++) f->cnt[s] = 1;
    f->total = 256;
    sv_rc_enc e;
    sv_rc_enc_init(&e);
    /* level L nodes = unique(pts >> L), canonical; the masks of level L+1 nodes in order */
    for (int L = depth - 1; L >= 0; L--) {
        size_t nc = 0;
        for (size_t i = 0; i < n; i++) {
            int32_t *q = b + 3 * nc;
            q[0] = pts[3 * i] >> L;
            q[1] = pts[3 * i + 1] >> L;
            q[2] = pts[3 * i + 2] >> L;
            nc++;
        }
        /* sorted by parent then child offset, so siblings are adjacent; drop repeats */
        qsort(b, nc, 3 * sizeof *b, cmp_parent);
        size_t u = 0;
        for (size_t i = 0; i < nc; i++)
            if (u == 0 || sv_coord_cmp(b + 3 * i, b + 3 * (u - 1)) != 0) memmove(b + 3 * u++, b + 3 * i, 12);
        nc = u;
        /* the parents in canonical order, each with its child mask */
        for (size_t i = 0; i < nc;) {
            const int32_t *q = b + 3 * i;
            int32_t px = q[0] >> 1, py = q[1] >> 1, pz = q[2] >> 1;
            int mask = 0;
            while (i < nc && (b[3 * i] >> 1) == px && (b[3 * i + 1] >> 1) == py && (b[3 * i + 2] >> 1) == pz) {
                mask |= 1 << ((b[3 * i] & 1) * 4 + (b[3 * i + 1] & 1) * 2 + (b[3 * i + 2] & 1));
                i++;
            }
            freq_build(f);
            uint32_t next = mask < 255 ? f->cdf[mask + 1] : 32768;
            sv_rc_encode(&e, f->cdf[mask], next - f->cdf[mask], 15);
            freq_add(f, mask);
        }
    }
    uint8_t *out = NULL;
    size_t nb = 0;
    size_t head = 2 + (n >= 128) + (n >= 16384) + (n >= 2097152);
    size_t sz = sv_rc_enc_finish(&e, &out, &nb) ? 0 : nb + head;
    free(out);
    free(b);
    free(f);
    return sz;
}

static size_t zlib_size(const int32_t *pts, size_t n)
{
    uLong src = (uLong)(n * 12);
    uLongf dst = compressBound(src);
    Bytef *buf = malloc(dst ? dst : 1);
    if (!buf) return 0;
    int rc = compress2(buf, &dst, (const Bytef *)pts, src, 9);
    free(buf);
    return rc == Z_OK ? (size_t)dst : 0;
}

typedef struct row {
    double bpp[3], enc_us, dec_us;
} row;

int main(int argc, char **argv)
{
    const char *dir = "../shared/meshes/test", *only = NULL, *cache = NULL;
    int ks[MAXK] = {128, 256, 512}, nk = 3, every = 1, reps = 3, baselines = 1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--dir") && i + 1 < argc) dir = argv[++i];
        else if (!strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
        else if (!strcmp(argv[i], "--cache") && i + 1 < argc) cache = argv[++i];
        else if (!strcmp(argv[i], "--every") && i + 1 < argc) every = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--reps") && i + 1 < argc) reps = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--octree-only")) baselines = 0;
        else if (!strcmp(argv[i], "--quick")) {
            nk = 2;
            every = 6;
        } else if (!strcmp(argv[i], "--k") && i + 1 < argc) {
            nk = 0;
            for (char *s = argv[++i]; *s && nk < MAXK;) {
                ks[nk++] = (int)strtol(s, &s, 10);
                if (*s == ',') s++;
                else break;
            }
        } else {
            fprintf(stderr, "usage: bench_coords [--dir DIR] [--k 128,256,512] [--only SUBSTR] "
                            "[--every N] [--cache DIR] [--quick] [--reps N] [--octree-only]\n");
            return 2;
        }
    }
    if (every < 1) every = 1;
    DIR *d = opendir(dir);
    if (!d) {
        fprintf(stderr, "bench_coords: cannot open %s\n", dir);
        return 1;
    }
    char **names = NULL;
    size_t nn = 0;
    for (struct dirent *e; (e = readdir(d));) {
        if (e->d_name[0] == '.' || !sv_mesh_readable_ext(e->d_name)) continue;
        if (only && !strstr(e->d_name, only)) continue;
        char **t = realloc(names, (nn + 1) * sizeof *names);
        if (!t) return 1;
        names = t;
        names[nn++] = strdup(e->d_name);
    }
    closedir(d);
    qsort(names, nn, sizeof *names, cmpstr);

    size_t nrun = (nn + (size_t)every - 1) / (size_t)every;
    row *rows = calloc(nrun * (size_t)nk + 1, sizeof *rows);
    size_t cnt[MAXK] = {0};
    if (!rows) return 1;
    printf("%-44s %4s %8s %8s %8s %8s %8s %8s\n", "mesh", "K", "points", "octree", "order0", "zlib",
           "enc_us", "dec_us");
    int fails = 0;
    for (size_t mi = 0; mi < nn; mi += (size_t)every) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", dir, names[mi]);
        sv_mesh m = {0};
        int have_mesh = 0;
        for (int ki = 0; ki < nk; ki++) {
            int32_t *pts = NULL;
            size_t n = 0;
            char cpath[4096];
            int cached = 0;
            if (cache) {
                snprintf(cpath, sizeof cpath, "%s/%s.%d.lat", cache, names[mi], ks[ki]);
                cached = load_cache(cpath, &pts, &n) == 0;
            }
            if (!cached) {
                if (!have_mesh && sv_mesh_read(path, &m)) {
                    fprintf(stderr, "%s: %s\n", names[mi], sv_last_error());
                    break;
                }
                have_mesh = 1;
                if (latents(&m, ks[ki], &pts, &n)) {
                    fprintf(stderr, "%s K=%d: %s\n", names[mi], ks[ki], sv_last_error());
                    continue;
                }
                if (cache) save_cache(cpath, pts, n);
            }
            if (n == 0) {
                free(pts);
                continue;
            }
            /* ours: best of reps for the times */
            uint8_t *s = NULL;
            size_t ns = 0;
            double te = 1e30, td = 1e30;
            int ok = 1;
            for (int r = 0; r < (reps > 0 ? reps : 1) && ok; r++) {
                free(s);
                double t0 = sv_now();
                ok = sv_octree_encode(pts, n, &s, &ns) == 0;
                double t1 = sv_now();
                int32_t *back = NULL;
                size_t nb = 0;
                ok = ok && sv_octree_decode(s, ns, n, &back, &nb) == 0;
                double t2 = sv_now();
                ok = ok && nb == n && memcmp(back, pts, 12 * n) == 0;
                free(back);
                if (t1 - t0 < te) te = t1 - t0;
                if (t2 - t1 < td) td = t2 - t1;
            }
            free(s);
            if (!ok) {
                fprintf(stderr, "%s K=%d: octree round trip FAILED: %s\n", names[mi], ks[ki],
                        sv_last_error());
                fails++;
                free(pts);
                continue;
            }
            row *rw = rows + (size_t)ki * nrun + cnt[ki]++;
            rw->bpp[0] = 8.0 * (double)ns / (double)n;
            rw->bpp[1] = baselines ? 8.0 * (double)order0_size(pts, n) / (double)n : 0.0;
            rw->bpp[2] = baselines ? 8.0 * (double)zlib_size(pts, n) / (double)n : 0.0;
            rw->enc_us = 1e6 * te / (double)n;
            rw->dec_us = 1e6 * td / (double)n;
            printf("%-44s %4d %8zu %8.3f %8.3f %8.3f %8.3f %8.3f\n", names[mi], ks[ki], n, rw->bpp[0],
                   rw->bpp[1], rw->bpp[2], rw->enc_us, rw->dec_us);
            fflush(stdout);
            free(pts);
        }
        if (have_mesh) sv_mesh_free(&m);
    }
    printf("\nmedian bits per latent point (time in microseconds per point)\n");
    printf("%4s %6s %8s %8s %8s %8s %8s\n", "K", "meshes", "octree", "order0", "zlib", "enc_us", "dec_us");
    double *v = malloc((nrun + 1) * sizeof *v);
    if (!v) return 1;
    for (int ki = 0; ki < nk; ki++) {
        double med[5];
        for (int c = 0; c < 5; c++) {
            for (size_t i = 0; i < cnt[ki]; i++) {
                const row *rw = rows + (size_t)ki * nrun + i;
                v[i] = c < 3 ? rw->bpp[c] : c == 3 ? rw->enc_us : rw->dec_us;
            }
            med[c] = median(v, cnt[ki]);
        }
        printf("%4d %6zu %8.3f %8.3f %8.3f %8.3f %8.3f\n", ks[ki], cnt[ki], med[0], med[1], med[2],
               med[3], med[4]);
    }
    printf("%s\n", GPCC_NOTE);
    free(v);
    free(rows);
    for (size_t i = 0; i < nn; i++) free(names[i]);
    free(names);
    return fails ? 1 : 0;
}
