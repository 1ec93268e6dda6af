/* Octree coder: see octree_coder.h.
 *
 * Level L+1 (the parents) is fully known when level L is coded, so each child bit can
 * look at all 26 neighbours of its parent. Coding the children of a level in raster
 * order (x, then y, then z) makes the 13 neighbours before the child at its own level
 * (the whole 3x3 of plane x - 1, the row y - 1 and the voxel z - 1) known as well;
 * for a thin surface shell these predict the child far better than the bits already
 * coded in the same node. The last child of a node whose first seven are empty is
 * occupied and costs nothing. */
#include "octree_coder.h"

#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "error.h"
#include "rangecoder.h"
#include "sparse.h"

/* ---- a hash set of points, indices into a coordinate array ---- */

typedef struct pset {
    uint32_t *slot; /* index + 1, 0 = empty */
    size_t mask;
    const int32_t *xyz;
} pset;

static size_t hash3(int64_t x, int64_t y, int64_t z)
{
    uint64_t k = (uint64_t)x * 0x9E3779B97F4A7C15ull ^ (uint64_t)y * 0xC2B2AE3D27D4EB4Full ^
                 (uint64_t)z * 0x165667B19E3779F9ull;
    return (size_t)(k ^ (k >> 31));
}

/* Empties the set and sizes it for up to count points (the slot array holds enough). */
static void pset_reset(pset *s, size_t count, const int32_t *xyz)
{
    size_t cap = 16;
    while (cap < 2 * count) cap *= 2;
    s->mask = cap - 1;
    s->xyz = xyz;
    memset(s->slot, 0, cap * sizeof *s->slot);
}

static void pset_insert(pset *s, uint32_t idx)
{
    const int32_t *p = s->xyz + 3 * (size_t)idx;
    size_t h = hash3(p[0], p[1], p[2]) & s->mask;
    while (s->slot[h]) h = (h + 1) & s->mask;
    s->slot[h] = idx + 1;
}

static int pset_has(const pset *s, int64_t x, int64_t y, int64_t z)
{
    if (x < 0 || y < 0 || z < 0 || x > INT32_MAX || y > INT32_MAX || z > INT32_MAX) return 0;
    size_t h = hash3(x, y, z) & s->mask;
    for (uint32_t v; (v = s->slot[h]) != 0; h = (h + 1) & s->mask) {
        const int32_t *p = s->xyz + 3 * (size_t)(v - 1);
        if (p[0] == x && p[1] == y && p[2] == z) return 1;
    }
    return 0;
}

/* ---- integer logistic mixing ---- */

/* 4096 / (1 + e^(-x / 256)) at x = -2048, -1920, ..., 2048 (rounded). */
static const int16_t squash_tab[33] = {1,    2,    4,    6,    10,   17,   27,   45,   74,
                                       120,  194,  311,  488,  747,  1102, 1546, 2048, 2550,
                                       2994, 3349, 3608, 3785, 3902, 3976, 4022, 4051, 4069,
                                       4079, 4086, 4090, 4092, 4094, 4095};

/* P(1) in 12 bits from the logit x (units of 1/256), linear between table points. */
/* Floor of v / 2^s for any sign (>> of a negative number is implementation-defined). */
static int64_t asr(int64_t v, int s)
{
    return v >= 0 ? v >> s : -((-v - 1) >> s) - 1;
}

static int squash(int x)
{
    if (x >= 2047) return 4095;
    if (x <= -2047) return 1;
    int i = (x + 2048) >> 7, f = (x + 2048) & 127;
    return (squash_tab[i] * (128 - f) + squash_tab[i + 1] * f + 64) >> 7;
}

/* A context's bit counter: P(1) in 16 bits, updated at rate 1 / (n + 1.5) for the
 * n-th bit seen until n reaches the limit, so a fresh context learns like a count. */
typedef struct counter {
    uint16_t p;
    uint8_t n;
} counter;

#define COUNT_LIMIT 20

static void counter_update(counter *c, int bit, const uint16_t *rate)
{
    int32_t target = bit ? 65535 : 0;
    c->p = (uint16_t)(c->p + (int32_t)asr((int64_t)(target - c->p) * rate[c->n], 16));
    if (c->n < COUNT_LIMIT) c->n++;
}

#define NM_ALONE 6    /* context models of a set coded alone */
#define NM 8          /* with a reference set (the frame before's): two more */
#define NIN (NM + 1)  /* mixer inputs: the models and a bias */
#define NSETS 32      /* mixer weight sets (16 without a reference) */
#define MIX_SHIFT 11
#define WMAX (1 << 22)
static const int model_bits[NM] = {13, 14, 15, 17, 16, 18, 12, 17};

#define APM_CTX 512 /* 256 without a reference */
#define APM_RATE 6

typedef struct coder {
    int nm;                /* the models in use: NM_ALONE, or NM with a reference set */
    int16_t stretch[4096]; /* inverse of squash */
    uint16_t rate[COUNT_LIMIT + 1];
    counter *m[NM];
    int32_t w[NSETS][NIN];
    uint16_t apm[APM_CTX][33]; /* refines the mixed P(1) per context, by its logit */
    sv_rc_enc *enc;
    sv_rc_dec *dec;
} coder;

static void coder_free(coder *c)
{
    for (int i = 0; i < NM; i++) free(c->m[i]);
}

static int coder_init(coder *c, int with_ref)
{
    memset(c, 0, sizeof *c);
    c->nm = with_ref ? NM : NM_ALONE;
    /* stretch(p) = the x whose squash is nearest p, by walking x upwards */
    int x = -2047;
    for (int p = 0; p < 4096; p++) {
        while (x < 2047 && squash(x) < p) x++;
        c->stretch[p] = (int16_t)x;
    }
    for (int n = 0; n <= COUNT_LIMIT; n++) c->rate[n] = (uint16_t)(65536 * 2 / (2 * n + 3));
    for (int i = 0; i < c->nm; i++) { /* memset left the others NULL */
        size_t n = (size_t)1 << model_bits[i];
        if (!(c->m[i] = malloc(n * sizeof *c->m[i]))) {
            coder_free(c);
            return sv_fail("octree coder: out of memory");
        }
        for (size_t j = 0; j < n; j++) c->m[i][j] = (counter){32768, 0};
    }
    for (int s = 0; s < NSETS; s++)
        for (int i = 0; i < NIN; i++) c->w[s][i] = i < c->nm ? (2 << 16) / c->nm : 0; /* sum 2: the models start out trusted */
    if (with_ref) /* the reference's models start out trusted (sum 3; tried on homer's latents: 167 bytes
                   * for a 10% change of 282 alone, 192 with the weights of a set alone) */
        for (int s = 0; s < NSETS; s++) {
            for (int i = 0; i < NM_ALONE; i++) c->w[s][i] = (1 << 15) / NM_ALONE;
            c->w[s][NM_ALONE] = 3 << 15, c->w[s][NM_ALONE + 1] = 1 << 16;
        }
    for (int a = 0; a < APM_CTX; a++)
        for (int j = 0; j < 33; j++) c->apm[a][j] = (uint16_t)(squash((j - 16) * 128) * 16);
    return 0;
}

/* Codes (or decodes, when c->dec is set) one bit under the contexts k[NM]. */
static int code_bit(coder *c, int bit, const uint32_t *k, int set, int actx)
{
    counter *m[NM];
    int x[NIN];
    const int nm = c->nm, nin = nm + 1; /* the bias is input nm */
    for (int i = 0; i < nm; i++) {
        m[i] = c->m[i] + k[i];
        x[i] = c->stretch[m[i]->p >> 4];
    }
    x[nm] = 256;
    int32_t *w = c->w[set];
    int64_t dot = 0;
    for (int i = 0; i < nin; i++) dot += (int64_t)w[i] * x[i];
    int64_t d = asr(dot, 16);
    int st = d > 2047 ? 2047 : d < -2047 ? -2047 : (int)d;
    int p = squash(st);
    uint16_t *t = c->apm[actx];
    int j = (st + 2048) >> 7, f = (st + 2048) & 127;
    uint32_t pa = (t[j] * (uint32_t)(128 - f) + t[j + 1] * (uint32_t)f) >> 7;
    uint32_t p16 = ((uint32_t)p * 16 + 3 * pa) >> 2;
    p16 = p16 < 16 ? 16 : p16 > 65520 ? 65520 : p16;
    if (c->dec) bit = sv_rc_decode_bit_p(c->dec, p16);
    else sv_rc_encode_bit_p(c->enc, p16, bit);
    int err = (bit << 12) - p;
    for (int i = 0; i < nin; i++) { /* clamped: no overflow on any stream */
        int32_t v = w[i] + (int32_t)asr((int64_t)x[i] * err, MIX_SHIFT);
        w[i] = v > WMAX ? WMAX : v < -WMAX ? -WMAX : v;
    }
    for (int i = 0; i < nm; i++) counter_update(m[i], bit, c->rate);
    int jn = j + (f >= 64); /* the nearer table point learns */
    t[jn] = (uint16_t)(t[jn] + (int32_t)asr((int32_t)(bit ? 65535 : 0) - t[jn], APM_RATE));
    return bit;
}

/* ---- the levels ---- */

/* Neighbour bit of the 3x3x3 block around a node: (a + 1) * 9 + (b + 1) * 3 + (c + 1). */
#define NB(a, b, c) (((a) + 1) * 9 + ((b) + 1) * 3 + ((c) + 1))

/* The 13 neighbours before a voxel in raster order: faces, edges, corners. */
static const int8_t causal[13][3] = {{-1, 0, 0},  {0, -1, 0},  {0, 0, -1},  {-1, -1, 0}, {-1, 1, 0},
                                     {-1, 0, -1}, {-1, 0, 1},  {0, -1, -1}, {0, -1, 1},  {-1, -1, -1},
                                     {-1, -1, 1}, {-1, 1, -1}, {-1, 1, 1}};

static int popcount32(uint32_t v)
{
    int n = 0;
    for (; v; v &= v - 1) n++;
    return n;
}

typedef struct level {
    coder *c;
    const int32_t *par;   /* parents, canonical order */
    size_t np;
    const pset *hp;       /* parents */
    int32_t *child;       /* children coded so far (canonical order) */
    size_t nc, cap;       /* count, and the most allowed */
    pset *hc;
    const int32_t *truth; /* encoder: the children to code */
    size_t ti, ntruth;
    uint32_t *pmask;      /* per parent: its 27-neighbourhood */
    uint8_t *pocc;        /* per parent: children found occupied */
    uint8_t tow[8][7];    /* per child offset: the 7 parent-level cells toward it */
    int fine;             /* coding the last level */
    const pset *ref;      /* the reference set at this level (NULL: none) */
} level;

static int visit(level *lv, size_t t, int dx, int dy, int dz)
{
    const int32_t *p = lv->par + 3 * t;
    int32_t X = 2 * p[0] + dx, Y = 2 * p[1] + dy, Z = 2 * p[2] + dz;
    int ci = dx * 4 + dy * 2 + dz;
    int bit = 0;
    if (lv->truth && lv->ti < lv->ntruth) {
        const int32_t *q = lv->truth + 3 * lv->ti;
        bit = q[0] == X && q[1] == Y && q[2] == Z;
    }
    if (ci == 7 && lv->pocc[t] == 0) {
        if (!bit && lv->truth) return sv_fail("octree: empty node"); /* cannot happen */
        bit = 1;
    } else {
        uint32_t pm = lv->pmask[t], tow = 0;
        for (int i = 0; i < 7; i++) tow |= ((pm >> lv->tow[ci][i]) & 1u) << i;
        uint32_t cz = 0;
        for (int i = 0; i < 13; i++)
            cz |= (uint32_t)pset_has(lv->hc, (int64_t)X + causal[i][0], (int64_t)Y + causal[i][1],
                                     (int64_t)Z + causal[i][2])
                  << i;
        uint32_t faces = cz & 7, edges = (cz >> 3) & 63, corners = cz >> 9;
        int rest = popcount32(edges) + popcount32(corners);
        int ncz = popcount32(cz);
        int npar = popcount32(pm) - 1;
        int qpar = npar < 3 ? 0 : npar < 5 ? 1 : npar < 7 ? 2 : npar < 9 ? 3 : npar < 11 ? 4
                 : npar < 14 ? 5 : npar < 18 ? 6 : 7;
        uint32_t f = (uint32_t)lv->fine;
        uint32_t far = 0; /* two voxels back along each axis */
        far |= (uint32_t)pset_has(lv->hc, (int64_t)X - 2, Y, Z);
        far |= (uint32_t)pset_has(lv->hc, X, (int64_t)Y - 2, Z) << 1;
        far |= (uint32_t)pset_has(lv->hc, X, Y, (int64_t)Z - 2) << 2;
        /* tow: the 7 parent-level cells the child touches; cz: the 13 causal neighbours
         * (faces, edges, corners); f: the last level. The models overlap on purpose:
         * small contexts learn fast on small sets, large ones win on large sets. */
        uint32_t k[NM];
        k[0] = tow | faces << 7 | (uint32_t)(rest < 3 ? rest : 3) << 10 | f << 12;
        k[1] = cz | f << 13;
        k[2] = tow | (uint32_t)(ncz < 15 ? ncz : 15) << 7 | (uint32_t)qpar << 11 | f << 14;
        k[3] = tow | faces << 7 | edges << 10 | f << 16;
        k[4] = tow | faces << 7 | far << 10 | (uint32_t)ci << 13;
        /* the parent's whole 26-neighbourhood, hashed (pays off from K = 256 on) */
        uint64_t hk = ((uint64_t)pm << 4 | (uint64_t)ci << 1 | f) * 0x9E3779B97F4A7C15ull;
        k[5] = (uint32_t)(hk >> (64 - 18));
        int set = popcount32(faces) | (popcount32(tow) > 3) << 2 | (int)f << 3, actx = (int)(tow | f << 7);
        if (lv->ref) { /* the reference's cell and its 6 face neighbours at this level */
            static const int8_t face6[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
            uint32_t rb = (uint32_t)pset_has(lv->ref, X, Y, Z), rf = 0;
            for (int i = 0; i < 6; i++)
                rf |= (uint32_t)pset_has(lv->ref, (int64_t)X + face6[i][0], (int64_t)Y + face6[i][1],
                                         (int64_t)Z + face6[i][2])
                      << i;
            k[6] = rb | (uint32_t)popcount32(rf) << 1 | faces << 4 | (uint32_t)(ncz < 15 ? ncz : 15) << 7 | f << 11;
            k[7] = rb | rf << 1 | tow << 7 | (uint32_t)popcount32(faces) << 14 | f << 16;
            set |= (int)rb << 4, actx |= (int)rb << 8;
        }
        bit = code_bit(lv->c, bit, k, set, actx);
    }
    if (bit) {
        if (lv->nc == lv->cap) return sv_fail("octree: more nodes than points (corrupt stream)");
        int32_t *o = lv->child + 3 * lv->nc;
        o[0] = X;
        o[1] = Y;
        o[2] = Z;
        pset_insert(lv->hc, (uint32_t)lv->nc);
        lv->nc++;
        lv->pocc[t]++;
        if (lv->truth) lv->ti++;
    }
    return 0;
}

/* Codes the children of all parents in raster order: for each x slab of parents, the
 * children with dx = 0 then dx = 1; within, for each row, dy = 0 then 1; then dz. */
static int code_level(level *lv)
{
    for (size_t t = 0; t < lv->np; t++) {
        const int32_t *p = lv->par + 3 * t;
        uint32_t m = 0;
        for (int a = -1; a <= 1; a++)
            for (int b = -1; b <= 1; b++)
                for (int c = -1; c <= 1; c++)
                    if ((a | b | c) == 0 || pset_has(lv->hp, (int64_t)p[0] + a, (int64_t)p[1] + b,
                                                     (int64_t)p[2] + c))
                        m |= 1u << NB(a, b, c);
        lv->pmask[t] = m;
        lv->pocc[t] = 0;
    }
    size_t checked = 0;
    for (size_t i = 0; i < lv->np;) {
        size_t j = i;
        while (j < lv->np && lv->par[3 * j] == lv->par[3 * i]) j++;
        for (int dx = 0; dx < 2; dx++)
            for (size_t k = i; k < j;) {
                size_t m = k;
                while (m < j && lv->par[3 * m + 1] == lv->par[3 * k + 1]) m++;
                for (int dy = 0; dy < 2; dy++)
                    for (size_t t = k; t < m; t++)
                        for (int dz = 0; dz < 2; dz++)
                            if (visit(lv, t, dx, dy, dz)) return -1;
                /* a hostile stream stops at its end, not after 8 * max_points bits */
                if (lv->c->dec && (checked += 4 * (m - k)) >= 4096) {
                    checked = 0;
                    if (sv_rc_dec_failed(lv->c->dec))
                        return sv_fail("octree: truncated or corrupt stream");
                }
                k = m;
            }
        i = j;
    }
    return 0;
}

static void init_toward(level *lv)
{
    for (int ci = 0; ci < 8; ci++) {
        int s[3] = {ci & 4 ? 1 : -1, ci & 2 ? 1 : -1, ci & 1 ? 1 : -1};
        int i = 0;
        for (int a = 0; a < 2; a++)
            for (int b = 0; b < 2; b++)
                for (int c = 0; c < 2; c++)
                    if (a | b | c) lv->tow[ci][i++] = (uint8_t)NB(a * s[0], b * s[1], c * s[2]);
    }
}

/* Work arrays for n points. */
typedef struct work {
    int32_t *a, *b;      /* parents and children, swapped per level */
    uint32_t *sa, *sb;   /* hash slots */
    uint32_t *pmask;
    uint8_t *pocc;
    int32_t *truth;      /* encoder only */
    int32_t *ra;         /* the reference set at a level, and its hash slots (with a reference) */
    uint32_t *sr;
} work;

static void work_free(work *w)
{
    free(w->a);
    free(w->b);
    free(w->sa);
    free(w->sb);
    free(w->pmask);
    free(w->pocc);
    free(w->truth);
    free(w->ra);
    free(w->sr);
}

static int work_alloc(work *w, size_t n, int enc, size_t rn)
{
    memset(w, 0, sizeof *w);
    if (rn) {
        size_t rcap = 16;
        while (rcap < 2 * rn) rcap *= 2;
        w->ra = malloc(3 * rn * sizeof *w->ra);
        w->sr = malloc(rcap * sizeof *w->sr);
        if (!w->ra || !w->sr) {
            work_free(w);
            return sv_fail("octree coder: out of memory for a reference of %zu points", rn);
        }
    }
    size_t cap = 16;
    while (cap < 2 * n) cap *= 2;
    w->a = malloc(3 * n * sizeof *w->a);
    w->b = malloc(3 * n * sizeof *w->b);
    w->sa = malloc(cap * sizeof *w->sa);
    w->sb = malloc(cap * sizeof *w->sb);
    w->pmask = malloc(n * sizeof *w->pmask);
    w->pocc = malloc(n);
    if (enc) w->truth = malloc(3 * n * sizeof *w->truth);
    if (!w->a || !w->b || !w->sa || !w->sb || !w->pmask || !w->pocc || (enc && !w->truth)) {
        work_free(w);
        return sv_fail("octree coder: out of memory for %zu points", n);
    }
    return 0;
}

/* unique(coords >> shift) in canonical order (a shift does not keep raster order:
 * (0, 5) < (1, 0) but (0, 2) > (0, 0), so sort again). */
static size_t shifted_unique(const int32_t *coords, size_t n, int shift, int32_t *out)
{
    for (size_t i = 0; i < 3 * n; i++) out[i] = coords[i] >> shift;
    if (shift) qsort(out, n, 3 * sizeof *out, sv_coord_qsort_cmp);
    size_t m = 0;
    for (size_t i = 0; i < n; i++) {
        const int32_t *p = out + 3 * i;
        if (m && out[3 * m - 3] == p[0] && out[3 * m - 2] == p[1] && out[3 * m - 1] == p[2]) continue;
        memmove(out + 3 * m, p, 3 * sizeof *p);
        m++;
    }
    return m;
}

/* The levels from depth - 1 down to 0, shared by both directions; ref (rn points,
 * canonical) the reference set or NULL. */
static int code_tree(coder *c, work *w, const int32_t *coords, size_t n, int depth, const int32_t *ref, size_t rn,
                     size_t *n_out)
{
    pset hr = {w->sr, 0, NULL};
    level lv;
    memset(&lv, 0, sizeof lv);
    lv.c = c;
    init_toward(&lv);
    pset hp = {w->sa, 0, NULL}, hc = {w->sb, 0, NULL};
    int32_t *par = w->a, *child = w->b;
    par[0] = par[1] = par[2] = 0;
    size_t np = 1;
    for (int L = depth - 1; L >= 0; L--) {
        pset_reset(&hp, np, par);
        for (size_t i = 0; i < np; i++) pset_insert(&hp, (uint32_t)i);
        size_t most = 8 * np < n ? 8 * np : n;
        pset_reset(&hc, most, child);
        lv.par = par;
        lv.np = np;
        lv.hp = &hp;
        lv.child = child;
        lv.nc = 0;
        lv.cap = n;
        lv.hc = &hc;
        lv.ti = 0;
        lv.truth = coords ? w->truth : NULL;
        lv.ntruth = coords ? shifted_unique(coords, n, L, w->truth) : 0;
        lv.pmask = w->pmask;
        lv.pocc = w->pocc;
        lv.fine = L == 0;
        lv.ref = NULL;
        if (ref && rn) {
            size_t m = shifted_unique(ref, rn, L, w->ra);
            pset_reset(&hr, m, w->ra);
            for (size_t i = 0; i < m; i++) pset_insert(&hr, (uint32_t)i);
            lv.ref = &hr;
        }
        if (code_level(&lv)) return -1;
        /* swap: the children are the next parents */
        int32_t *t = par;
        par = child;
        child = t;
        uint32_t *s = hp.slot;
        hp.slot = hc.slot;
        hc.slot = s;
        np = lv.nc;
    }
    if (par != w->a) memcpy(w->a, par, 3 * np * sizeof *par);
    *n_out = np;
    return 0;
}

static int depth_of(const int32_t *coords, size_t n)
{
    uint32_t all = 0;
    for (size_t i = 0; i < 3 * n; i++) all |= (uint32_t)coords[i];
    int d = 0;
    while (d < 31 && (all >> d)) d++;
    return d;
}

int sv_octree_encode(const int32_t *coords, size_t n, uint8_t **out, size_t *out_n)
{
    return sv_octree_encode_ref(coords, n, NULL, 0, out, out_n);
}

int sv_octree_decode(const uint8_t *buf, size_t n, size_t max_points, int32_t **coords, size_t *n_out)
{
    return sv_octree_decode_ref(buf, n, max_points, NULL, 0, coords, n_out);
}

/* A reference set must be canonical (its levels are built by the same shifts). */
static int check_points(const int32_t *coords, size_t n, const char *what)
{
    if (n > SV_OCTREE_MAX_POINTS) return sv_fail("octree: %s of %zu points (at most %zu)", what, n, SV_OCTREE_MAX_POINTS);
    for (size_t i = 0; i < n; i++) {
        const int32_t *p = coords + 3 * i;
        if (p[0] < 0 || p[1] < 0 || p[2] < 0)
            return sv_fail("octree: point %zu of the %s has a negative coordinate", i, what);
        if (i) {
            const int32_t *q = p - 3;
            int c = q[0] != p[0] ? (q[0] < p[0] ? -1 : 1)
                  : q[1] != p[1] ? (q[1] < p[1] ? -1 : 1)
                  : q[2] != p[2] ? (q[2] < p[2] ? -1 : 1) : 0;
            if (c >= 0)
                return sv_fail("octree: the %s's points not in canonical order (sorted, distinct) at %zu", what, i);
        }
    }
    return 0;
}

int sv_octree_encode_ref(const int32_t *coords, size_t n, const int32_t *ref, size_t rn, uint8_t **out,
                         size_t *out_n)
{
    *out = NULL;
    *out_n = 0;
    if (!ref) rn = 0;
    if (check_points(coords, n, "set") || (rn && check_points(ref, rn, "reference"))) return -1;
    int depth = depth_of(coords, n);
    uint8_t head[11];
    size_t nh = 0;
    head[nh++] = (uint8_t)depth;
    nh += sv_put_varint(head + nh, n);
    uint8_t *body = NULL;
    size_t nb = 0;
    if (depth > 0) {
        coder c;
        work w;
        if (coder_init(&c, rn > 0)) return -1;
        if (work_alloc(&w, n, 1, rn)) {
            coder_free(&c);
            return -1;
        }
        sv_rc_enc enc;
        sv_rc_enc_init(&enc);
        c.enc = &enc;
        size_t got = 0;
        int rc = code_tree(&c, &w, coords, n, depth, ref, rn, &got);
        coder_free(&c);
        work_free(&w);
        if (rc) {
            sv_rc_enc_free(&enc);
            return -1;
        }
        if (sv_rc_enc_finish(&enc, &body, &nb)) return -1;
    }
    uint8_t *o = malloc(nh + nb);
    if (!o) {
        free(body);
        return sv_fail("octree: out of memory");
    }
    memcpy(o, head, nh);
    if (nb) memcpy(o + nh, body, nb);
    free(body);
    *out = o;
    *out_n = nh + nb;
    return 0;
}

int sv_octree_decode_ref(const uint8_t *buf, size_t n, size_t max_points, const int32_t *ref, size_t rn,
                         int32_t **coords, size_t *n_out)
{
    *coords = NULL;
    *n_out = 0;
    if (!ref) rn = 0;
    if (rn && check_points(ref, rn, "reference")) return -1;
    if (n < 2) return sv_fail("octree: stream of %zu bytes is too short", n);
    int depth = buf[0];
    if (depth > 31) return sv_fail("octree: depth %d (at most 31)", depth);
    uint64_t count = 0;
    size_t pos = 1 + sv_get_varint(buf + 1, n - 1, &count);
    if (pos == 1) return sv_fail("octree: truncated or overlong point count");
    if (count > max_points || count > SV_OCTREE_MAX_POINTS)
        return sv_fail("octree: %llu points (at most %zu allowed)", (unsigned long long)count,
                       max_points < SV_OCTREE_MAX_POINTS ? max_points : SV_OCTREE_MAX_POINTS);
    size_t np = (size_t)count;
    if (np == 0 || depth == 0) {
        if (pos != n || np > 1 || (np == 0 && depth != 0))
            return sv_fail("octree: inconsistent header");
        if (np == 1 && !(*coords = calloc(3, sizeof **coords))) return sv_fail("octree: out of memory");
        *n_out = np;
        return 0;
    }
    coder c;
    work w;
    if (coder_init(&c, rn > 0)) return -1;
    if (work_alloc(&w, np, 0, rn)) {
        coder_free(&c);
        return -1;
    }
    sv_rc_dec dec;
    sv_rc_dec_init(&dec, buf + pos, n - pos);
    c.dec = &dec;
    size_t got = 0;
    int rc = code_tree(&c, &w, NULL, np, depth, ref, rn, &got);
    coder_free(&c);
    if (!rc && sv_rc_dec_failed(&dec)) rc = sv_fail("octree: truncated or corrupt stream");
    if (!rc && got != np) rc = sv_fail("octree: %zu points decoded, header says %zu", got, np);
    if (rc) {
        work_free(&w);
        return -1;
    }
    *coords = w.a;
    w.a = NULL;
    work_free(&w);
    *n_out = np;
    return 0;
}
