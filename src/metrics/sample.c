#include "sample.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"

/* xoshiro256** (Blackman and Vigna), seeded through splitmix64 as its authors advise. */
typedef struct {
    uint64_t s[4];
} rng;

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

static void rng_seed(rng *r, uint64_t seed, uint64_t stream)
{
    /* Mix the stream in through one splitmix step so nearby (seed, stream) pairs
     * start far apart. */
    uint64_t x = seed;
    uint64_t y = splitmix64(&x) ^ stream;
    for (int i = 0; i < 4; i++) r->s[i] = splitmix64(&y);
}

static uint64_t rng_next(rng *r)
{
    uint64_t *s = r->s;
    uint64_t out = rotl(s[1] * 5, 7) * 9;
    uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return out;
}

/* Uniform in [0, 1) with 53 random bits. */
static double rng_unit(rng *r) { return (double)(rng_next(r) >> 11) * 0x1p-53; }

/* Twice the area vector of face f, in double. */
static void face_cross(const sv_mesh *m, size_t f, double n[3])
{
    const uint32_t *t = m->faces + 3 * f;
    const float *a = m->verts + 3 * (size_t)t[0];
    const float *b = m->verts + 3 * (size_t)t[1];
    const float *c = m->verts + 3 * (size_t)t[2];
    double u[3], v[3];
    for (int k = 0; k < 3; k++) {
        u[k] = (double)b[k] - a[k];
        v[k] = (double)c[k] - a[k];
    }
    n[0] = u[1] * v[2] - u[2] * v[1];
    n[1] = u[2] * v[0] - u[0] * v[2];
    n[2] = u[0] * v[1] - u[1] * v[0];
}

void sv_samples_free(sv_samples *s)
{
    free(s->p);
    free(s->normal);
    free(s->face);
    memset(s, 0, sizeof *s);
}

int sv_sample_surface(const sv_mesh *m, size_t n, uint64_t seed, uint64_t stream,
                      sv_samples *out)
{
    memset(out, 0, sizeof *out);
    if (n == 0) return sv_fail("no samples requested");
    if (m->nfaces == 0) return sv_fail("the mesh has no faces");
    if (n > SIZE_MAX / (3 * sizeof(double))) return sv_fail("too many samples (%zu)", n);

    /* cum[f] = total area of faces 0..f; a zero-area face repeats its predecessor's
     * value and so can never be the first entry above a draw. */
    double *cum = malloc(m->nfaces * sizeof *cum);
    if (!cum) return sv_fail("out of memory for %zu face areas", m->nfaces);
    double total = 0;
    size_t last = 0; /* last face of positive area */
    for (size_t f = 0; f < m->nfaces; f++) {
        double c[3];
        face_cross(m, f, c);
        double a = 0.5 * sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        if (a > 0) {
            total += a;
            last = f;
        }
        cum[f] = total;
    }
    if (!(total > 0) || !isfinite(total)) {
        free(cum);
        return sv_fail("the mesh has no face of positive area (all %zu faces are degenerate)",
                       m->nfaces);
    }

    out->p = malloc(3 * n * sizeof *out->p);
    out->normal = malloc(3 * n * sizeof *out->normal);
    out->face = malloc(n * sizeof *out->face);
    if (!out->p || !out->normal || !out->face) {
        free(cum);
        sv_samples_free(out);
        return sv_fail("out of memory for %zu samples", n);
    }
    out->n = n;

    rng r;
    rng_seed(&r, seed, stream);
    for (size_t i = 0; i < n; i++) {
        double u = rng_unit(&r) * total;
        /* First face with cum > u. */
        size_t lo = 0, hi = m->nfaces;
        while (lo < hi) {
            size_t mid = lo + (hi - lo) / 2;
            if (cum[mid] > u) hi = mid;
            else lo = mid + 1;
        }
        /* u * total can round up to total itself. */
        size_t f = lo < m->nfaces ? lo : last;

        const uint32_t *t = m->faces + 3 * f;
        const float *a = m->verts + 3 * (size_t)t[0];
        const float *b = m->verts + 3 * (size_t)t[1];
        const float *c = m->verts + 3 * (size_t)t[2];
        double s = sqrt(rng_unit(&r)), r2 = rng_unit(&r);
        double wa = 1 - s, wb = s * (1 - r2), wc = s * r2;
        double nc[3];
        face_cross(m, f, nc);
        double len = sqrt(nc[0] * nc[0] + nc[1] * nc[1] + nc[2] * nc[2]);
        for (int k = 0; k < 3; k++) {
            out->p[3 * i + k] = wa * a[k] + wb * b[k] + wc * c[k];
            out->normal[3 * i + k] = nc[k] / len;
        }
        out->face[i] = (uint32_t)f;
    }
    free(cum);
    return 0;
}
