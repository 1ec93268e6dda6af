#include "sir.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "error.h"
#include "parallel.h"
#include "smc.h"

double sv_sir_spacing(int res) { return 2.0 / (res - 1); }

double sv_sir_tau(int res, double band) { return band * 1.7320508075688772 * sv_sir_spacing(res); }

void sv_sir_free(sv_sir *s)
{
    free(s->ijk);
    free(s->dist);
    memset(s, 0, sizeof *s);
}

/* ---- the packed form ---- */

#define PACK_HEAD (4 + 8 + 32 + 8)

/* Grid index (i, j, k) as one number, i first: sorted SIRs are increasing in it. */
static uint64_t linear(const int32_t *p, uint64_t K) { return ((uint64_t)p[0] * K + (uint64_t)p[1]) * K + (uint64_t)p[2]; }

int sv_sir_pack(const sv_sir *s, uint8_t **buf, size_t *n)
{
    *buf = NULL, *n = 0;
    if (s->n > (SIZE_MAX - PACK_HEAD) / 16) return sv_fail("a SIR of %zu voxels is too large to pack", s->n);
    uint8_t *b = malloc(PACK_HEAD + 14 * s->n), *p = b; /* a varint takes at most 10 bytes */
    if (!b) return sv_fail("out of memory packing %zu voxels", s->n);
    sv_put_u32(p, (uint32_t)s->res), p += 4;
    sv_put_f64(p, s->band), p += 8;
    for (int r = 0; r < 3; r++) sv_put_f64(p, s->norm.center[r]), p += 8;
    sv_put_f64(p, s->norm.scale), p += 8;
    sv_put_u64(p, (uint64_t)s->n), p += 8;
    for (size_t i = 0; i < s->n; i++) sv_put_f32(p, s->dist[i]), p += 4;
    /* the indices as gaps: sorted, so one or two bytes each instead of twelve */
    uint64_t prev = 0, K = (uint64_t)s->res;
    for (size_t i = 0; i < s->n; i++) {
        uint64_t x = linear(s->ijk + 3 * i, K);
        if (i && x <= prev) {
            free(b);
            return sv_fail("packing a SIR whose voxels are not strictly sorted");
        }
        p += sv_put_varint(p, i ? x - prev - 1 : x);
        prev = x;
    }
    *buf = b, *n = (size_t)(p - b);
    return 0;
}

int sv_sir_unpack(const uint8_t *buf, size_t n, sv_sir *out)
{
    memset(out, 0, sizeof *out);
    if (n < PACK_HEAD) return sv_fail("packed SIR: %zu bytes, shorter than its header", n);
    const uint8_t *p = buf;
    uint32_t res = sv_get_u32(p);
    double band = sv_get_f64(p + 4), c[3], scale;
    for (int r = 0; r < 3; r++) c[r] = sv_get_f64(p + 12 + 8 * r);
    scale = sv_get_f64(p + 36);
    uint64_t count = sv_get_u64(p + 44);
    p += PACK_HEAD;
    if (res < SV_RES_MIN || res > SV_RES_MAX) return sv_fail("packed SIR: K = %u out of range", res);
    if (!(band > 0.0 && band <= 64.0) || !(scale > 0.0 && isfinite(scale)) || !isfinite(c[0]) ||
        !isfinite(c[1]) || !isfinite(c[2]))
        return sv_fail("packed SIR: invalid band or normalisation");
    /* every voxel takes at least 5 bytes, so the count is bounded by the size */
    if (count > (uint64_t)(n - PACK_HEAD) / 5)
        return sv_fail("packed SIR: %zu bytes cannot hold the %llu voxels it counts", n, (unsigned long long)count);
    sv_sir s = {.res = (int)res, .band = band, .n = (size_t)count};
    memcpy(s.norm.center, c, sizeof c);
    s.norm.scale = scale;
    s.ijk = malloc((s.n ? s.n : 1) * 3 * sizeof *s.ijk);
    s.dist = malloc((s.n ? s.n : 1) * sizeof *s.dist);
    if (!s.ijk || !s.dist) {
        sv_sir_free(&s);
        return sv_fail("out of memory for %zu voxels", s.n);
    }
    int bad = 0;
    for (size_t i = 0; i < s.n; i++) {
        s.dist[i] = sv_get_f32(p + 4 * i);
        bad |= !isfinite(s.dist[i]);
    }
    p += 4 * s.n;
    const uint8_t *end = buf + n;
    const uint64_t K = res, cells = K * K * K;
    uint64_t x = 0;
    for (size_t i = 0; i < s.n && !bad; i++) {
        uint64_t gap;
        size_t k = sv_get_varint(p, (size_t)(end - p), &gap);
        /* one encoding per number (no padded varints), and inside the grid */
        if (!k || (k > 1 && p[k - 1] == 0) || gap >= cells || (x = i ? x + 1 + gap : gap) >= cells) {
            bad = 1;
            break;
        }
        p += k;
        s.ijk[3 * i] = (int32_t)(x / (K * K));
        s.ijk[3 * i + 1] = (int32_t)(x / K % K);
        s.ijk[3 * i + 2] = (int32_t)(x % K);
    }
    if (bad || p != end) {
        sv_sir_free(&s);
        return sv_fail("packed SIR: a distance not finite, an index outside the grid, or a size that does not match");
    }
    *out = s;
    return 0;
}

/* Where a SIR's grid sits in a whole-voxel index space: when the world position of
 * grid index 0 on axis r is (to 1e-7 voxel) a whole number off[r] of voxels v from the
 * origin, its level set is written with indices i + off[r] and no translation on that axis,
 * so a grid that came from a foreign level set (sv_foreign_to_sir) goes back to that
 * grid's own index space, voxel for voxel. Returns the axes so placed, as bits. */
static int index_offset(const double origin[3], double v, int res, int32_t off[3])
{
    int placed = 0;
    for (int r = 0; r < 3; r++) {
        off[r] = 0;
        double k = nearbyint(origin[r] / v);
        if (fabs(k) < (double)(INT32_MAX / 2 - res) && fabs(origin[r] - k * v) <= 1e-7 * v)
            off[r] = (int32_t)k, placed |= 1 << r;
    }
    return placed;
}

int sv_sir_to_levelset(const sv_sir *s, sv_levelset *ls)
{
    memset(ls, 0, sizeof *ls);
    double unit = sv_norm_unit(&s->norm), h = sv_sir_spacing(s->res);
    ls->n = s->n;
    ls->ijk = malloc((s->n ? s->n : 1) * 3 * sizeof(int32_t));
    ls->value = malloc((s->n ? s->n : 1) * sizeof(float));
    if (!ls->ijk || !ls->value) {
        sv_levelset_free(ls);
        return sv_fail("out of memory for %zu voxels", s->n);
    }
    memcpy(ls->ijk, s->ijk, s->n * 3 * sizeof(int32_t));
    for (size_t i = 0; i < s->n; i++) ls->value[i] = (float)(s->dist[i] * unit);
    /* index i -> normalised -1 + i h -> world c + (-1 + i h) * unit */
    ls->voxel_size = h * unit;
    double origin[3];
    int32_t off[3];
    for (int r = 0; r < 3; r++) origin[r] = s->norm.center[r] - unit;
    int placed = index_offset(origin, ls->voxel_size, s->res, off);
    for (int r = 0; r < 3; r++) {
        ls->xform[4 * r + r] = ls->voxel_size;
        ls->xform[4 * r + 3] = placed >> r & 1 ? 0.0 : origin[r];
    }
    for (size_t i = 0; i < 3 * s->n; i++) ls->ijk[i] += off[i % 3];
    ls->background = sv_sir_tau(s->res, s->band) * unit;
    strcpy(ls->name, "surface");
    ls->has_meta = 1;
    memcpy(ls->center, s->norm.center, sizeof ls->center);
    ls->scale = s->norm.scale;
    ls->res = s->res;
    ls->band = s->band;
    strcpy(ls->version, "sirvdb " SIRVDB_VERSION);
    return 0;
}

int sv_levelset_to_sir(const sv_levelset *ls, sv_sir *out)
{
    memset(out, 0, sizeof *out);
    if (!ls->has_meta || ls->res < SV_RES_MIN || ls->res > SV_RES_MAX || !(ls->band > 0.0) ||
        !(ls->scale > 0.0))
        return 1;
    sv_sir s = {.res = ls->res, .band = ls->band};
    memcpy(s.norm.center, ls->center, sizeof s.norm.center);
    s.norm.scale = ls->scale;
    double unit = sv_norm_unit(&s.norm), h = sv_sir_spacing(s.res), vs = h * unit;
    double origin[3];
    int32_t off[3];
    for (int r = 0; r < 3; r++) origin[r] = s.norm.center[r] - unit;
    int placed = index_offset(origin, vs, s.res, off);
    for (int r = 0; r < 3; r++) /* our transform: uniform voxel size, origin at -1 */
        for (int c = 0; c < 4; c++) {
            double want = c == 3 ? (placed >> r & 1 ? 0.0 : origin[r]) : c == r ? vs : 0.0;
            if (fabs(ls->xform[4 * r + c] - want) > 1e-9 * (fabs(want) + unit)) return 1;
        }
    for (size_t i = 0; i < 3 * ls->n; i++)
        if (ls->ijk[i] - off[i % 3] < 0 || ls->ijk[i] - off[i % 3] >= s.res) return 1;
    s.ijk = malloc((ls->n ? ls->n : 1) * 3 * sizeof *s.ijk);
    s.dist = malloc((ls->n ? ls->n : 1) * sizeof *s.dist);
    if (!s.ijk || !s.dist) {
        sv_sir_free(&s);
        return sv_fail("out of memory for %zu voxels", ls->n);
    }
    /* the band: all of a file mesh2vdb wrote; a wider one (--half-width) is trimmed to it */
    double tau = sv_sir_tau(s.res, s.band);
    for (size_t i = 0; i < ls->n; i++) {
        double d = ls->value[i] / unit;
        if (!(fabs(d) < tau * (1.0 + 1e-6))) continue; /* (float storage rounds at the edge) */
        for (int r = 0; r < 3; r++) s.ijk[3 * s.n + r] = ls->ijk[3 * i + r] - off[r];
        s.dist[s.n++] = (float)d;
    }
    *out = s;
    return 0;
}

/* A margin of voxels each side of a foreign band: the decoder's candidates around it. */
enum { FOREIGN_MARGIN = 2 };

int64_t sv_foreign_res(const int32_t lo[3], const int32_t hi[3])
{
    int64_t extent = 0;
    for (int r = 0; r < 3; r++)
        if ((int64_t)hi[r] - lo[r] + 1 > extent) extent = (int64_t)hi[r] - lo[r] + 1;
    int64_t K = extent + 2 * FOREIGN_MARGIN;
    return K < SV_RES_MIN ? SV_RES_MIN : K;
}

int sv_foreign_bounds(const sv_levelset *ls, double band, int32_t lo[3], int32_t hi[3])
{
    const double *x = ls->xform, v = x[0];
    if (!(v > 0.0) || !isfinite(v)) return 1;
    for (int r = 0; r < 3; r++) { /* a uniform scale and a finite translation, nothing else */
        if (!isfinite(x[4 * r + 3]) || fabs(x[4 * r + 3]) > 1e300) return 1;
        for (int c = 0; c < 3; c++)
            if (!(fabs(x[4 * r + c] - (r == c ? v : 0.0)) <= 1e-9 * v)) return 1;
    }
    /* tau in voxels does not depend on K: B sqrt(3) */
    double tau = band * sqrt(3.0) * v;
    if (!(ls->background >= tau * (1.0 - 1e-6))) return 1; /* its band is thinner than ours */
    size_t n = 0;
    for (int r = 0; r < 3; r++) lo[r] = INT32_MAX, hi[r] = INT32_MIN;
    for (size_t i = 0; i < ls->n; i++) {
        if (!(fabs(ls->value[i]) < tau)) continue;
        n++;
        for (int r = 0; r < 3; r++) {
            int32_t c = ls->ijk[3 * i + r];
            lo[r] = c < lo[r] ? c : lo[r], hi[r] = c > hi[r] ? c : hi[r];
        }
    }
    if (n == 0) return 1;
    for (int r = 0; r < 3; r++)
        if ((int64_t)lo[r] - FOREIGN_MARGIN < INT32_MIN / 2 || (int64_t)hi[r] > INT32_MAX / 2) return 1;
    return sv_foreign_res(lo, hi) > SV_RES_MAX ? 1 : 0;
}

int sv_foreign_place(const sv_levelset *ls, double band, const int32_t lo[3], const int32_t hi[3], sv_sir *out)
{
    memset(out, 0, sizeof *out);
    const double *x = ls->xform, v = x[0], tau = band * sqrt(3.0) * v;
    int64_t K = sv_foreign_res(lo, hi);
    if (K > SV_RES_MAX) return sv_fail("a level set's grid of K = %lld, over %d", (long long)K, SV_RES_MAX);
    sv_sir s = {.res = (int)K, .band = band};
    double unit = v / sv_sir_spacing(s.res); /* h unit = v */
    s.norm.scale = unit * SV_NORM_SPAN;
    int32_t off[3];
    for (int r = 0; r < 3; r++) {
        off[r] = lo[r] - FOREIGN_MARGIN;
        s.norm.center[r] = x[4 * r + 3] + (double)off[r] * v + unit;
    }
    size_t n = 0;
    for (size_t i = 0; i < ls->n; i++) {
        if (!(fabs(ls->value[i]) < tau)) continue;
        for (int r = 0; r < 3; r++)
            if (ls->ijk[3 * i + r] < lo[r] || ls->ijk[3 * i + r] > hi[r]) return sv_fail("a level set outside the grid's bounds");
        n++;
    }
    s.ijk = malloc((n ? n : 1) * 3 * sizeof *s.ijk);
    s.dist = malloc((n ? n : 1) * sizeof *s.dist);
    if (!s.ijk || !s.dist) {
        sv_sir_free(&s);
        return sv_fail("out of memory for %zu voxels", n);
    }
    for (size_t i = 0; i < ls->n; i++) { /* sorted (i, j, k): the shift keeps the order */
        if (!(fabs(ls->value[i]) < tau)) continue;
        for (int r = 0; r < 3; r++) s.ijk[3 * s.n + r] = ls->ijk[3 * i + r] - off[r];
        s.dist[s.n++] = (float)(ls->value[i] / unit);
    }
    *out = s;
    return 0;
}

int sv_foreign_to_sir(const sv_levelset *ls, double band, sv_sir *out)
{
    memset(out, 0, sizeof *out);
    int32_t lo[3], hi[3];
    int r = sv_foreign_bounds(ls, band, lo, hi);
    return r ? r : sv_foreign_place(ls, band, lo, hi, out);
}

int sv_vdb_file_to_mesh(const char *path, sv_mesh *out)
{
    sv_levelset ls;
    if (sv_vdb_read(path, NULL, &ls)) return -1;
    int rc = sv_smc(ls.n, ls.ijk, ls.value, ls.xform, 0, out);
    sv_levelset_free(&ls);
    if (rc == 0 && out->nfaces == 0) {
        sv_mesh_free(out);
        return sv_fail("%s: the level set has no zero crossing (empty surface)", path);
    }
    return rc;
}
