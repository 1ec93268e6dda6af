#include "codec.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "bytes.h"
#include "checksum.h"
#include "clock.h"
#include "error.h"
#include "latent_coder.h"
#include "mesh_topology.h"
#include "metrics.h"
#include "octree_coder.h"
#include "surface.h"

int sv_codec_input(const sv_sir *sir, sv_sparse *t)
{
    if (sv_sparse_alloc(t, sir->n, 1)) return -1;
    double tau = sv_sir_tau(sir->res, sir->band);
    memcpy(t->coords, sir->ijk, sir->n * 3 * sizeof *t->coords);
    for (size_t i = 0; i < sir->n; i++) {
        double v = sir->dist[i] / tau;
        t->feats[i] = (float)(v < -1.0 ? -1.0 : v > 1.0 ? 1.0 : v);
    }
    return 0;
}

double sv_codec_rate_of(uint32_t field) { return (double)field / (double)SV_SIRZ_RATE_ONE; }

/* Rate control's measure of a candidate decode: the surface Chamfer-L1 between the
 * decoded surface and the input band's own surface (both by sparse marching cubes), on
 * EFFORT_SAMPLES points per surface: what `sirvdb eval` would rank, at a fraction of its
 * cost. (A per-voxel error of the band prefers keeping more voxels and makes surfaces
 * worse: homer +0.8% / +2.6% surface Chamfer-L1 at efforts 1 / 2.) */
#define EFFORT_SAMPLES 20000

static int decode_error(const sv_eval_ref *truth, const sv_sparse *dec, const sv_sir *like, double *err,
                        size_t *holes)
{
    sv_sir s = {0};
    s.res = like->res, s.band = like->band, s.norm = like->norm;
    s.ijk = malloc((dec->n ? dec->n : 1) * 3 * sizeof *s.ijk);
    s.dist = malloc((dec->n ? dec->n : 1) * sizeof *s.dist);
    if (!s.ijk || !s.dist) {
        sv_sir_free(&s);
        return sv_fail("out of memory");
    }
    double tau = sv_sir_tau(like->res, like->band);
    for (size_t i = 0; i < dec->n; i++) {
        const int32_t *c = dec->coords + 3 * i;
        if (c[0] >= like->res || c[1] >= like->res || c[2] >= like->res) continue;
        memcpy(s.ijk + 3 * s.n, c, 3 * sizeof *c);
        double v = dec->feats[i];
        s.dist[s.n++] = (float)((v < -1.0 ? -1.0 : v > 1.0 ? 1.0 : v) * tau);
    }
    sv_mesh m = {0};
    sv_metrics met;
    int rc = sv_sir_mesh(&s, &m);
    sv_sir_free(&s);
    *holes = SIZE_MAX;
    if (!rc && m.nfaces == 0) {
        *err = INFINITY;
    } else if (!rc) {
        sv_topology tp;
        rc = sv_eval_test(truth, &m, &met) || sv_mesh_topology(&m, &tp);
        *err = met.surface_chamfer_l1;
        if (!rc) *holes = tp.boundary_edges;
    }
    sv_mesh_free(&m);
    return rc;
}

/* The count multipliers effort searches (per level s >= 1, and level 0), ascending effort. */
static const double effort_coarse[SV_CODEC_MAX_EFFORT + 1][4] = {{1.0}, {1.0, 1.04, 1.08}, {1.0, 1.03, 1.06, 1.1}};
static const double effort_fine[SV_CODEC_MAX_EFFORT + 1][3] = {{1.0}, {1.0}, {0.98, 1.0, 1.02}};

int sv_codec_encode(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                    uint8_t **out, size_t *out_n, sv_codec_stats *st)
{
    return sv_codec_encode_effort(sir, m, be, rate, 0, out, out_n, st);
}

/* The rate position as the header's fixed-point field, checked against the model, and
 * the gains (and inverse gains) of the stored value. */
static int rate_position(const sv_snc_model *m, double rate, uint32_t *field, float *gain, float *igain)
{
    double top = m->nrates > 0 ? (double)(m->nrates - 1) : 0.0;
    if (!(rate >= 0.0 && rate <= top)) return sv_fail("rate %g outside the model's range 0..%g", rate, top);
    *field = (uint32_t)nearbyint(rate * SV_SIRZ_RATE_ONE);
    if (m->arch.width > SV_SNC_MAX_WIDTH) return sv_fail("model width %d is not supported", m->arch.width);
    return sv_snc_rate_gains(m, sv_codec_rate_of(*field), gain, igain);
}

/* The encoder network's bytes per voxel of a pass, measured on the helical gear (hires)
 * at K = 512 and 1024, OpenCL on PoCL (benchmarks/SCALE.md), with room; what every voxel
 * of the band costs besides, tiled or not (the SIR, the network's input, the tiles' sort
 * keys); the base as the decoder's. */
#define ENCODE_BYTES_PER_VOXEL 320.0
#define ENCODE_FIXED_BYTES_PER_VOXEL 48.0
#define ENCODE_BASE_BYTES (128.0 * 1048576.0)

long sv_codec_encoder_tile(const sv_sir *sir, const sv_snc_model *m, size_t max_memory, double *need)
{
    if (!max_memory) max_memory = sv_codec_default_max_memory();
    const double fixed = ENCODE_BASE_BYTES + ENCODE_FIXED_BYTES_PER_VOXEL * (double)sir->n, room = (double)max_memory - fixed;
    size_t max_voxels = room > 0.0 ? (size_t)(room / ENCODE_BYTES_PER_VOXEL) : 0, densest = 0;
    const sv_sparse coords = {.n = sir->n, .c = 1, .coords = sir->ijk}; /* the tile search reads coordinates only */
    long tile = sv_snc_encode_tile(&coords, &m->arch, max_voxels, &densest);
    *need = fixed + ENCODE_BYTES_PER_VOXEL * (double)densest;
    if (tile >= 0) return tile;
    if (*need > (double)max_memory) return 0; /* no tile fits: the caller says so */
    return -1;
}

int sv_codec_analyse(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                     size_t max_memory, sv_sparse *v, size_t counts[SV_SIRZ_MAX_STAGES], sv_codec_stats *st)
{
    memset(v, 0, sizeof *v);
    for (int s = 0; s < SV_SIRZ_MAX_STAGES; s++) counts[s] = 0;
    if (m->arch.stages > SV_SIRZ_MAX_STAGES) return sv_fail("model has %d stages", m->arch.stages);
    if (m->ncdf <= 0) return sv_fail("the model has no CDF tables (not exported for coding)");
    if (sir->n == 0) return sv_fail("nothing to compress: no voxel lies within the band");
    uint32_t field;
    float gain[SV_SNC_MAX_WIDTH];
    if (rate_position(m, rate, &field, gain, NULL)) return -1;
    sv_sparse in = {0};
    double t0 = sv_now(), need = 0.0;
    if (!max_memory) max_memory = sv_codec_default_max_memory();
    int tiles = 1;
    long tile = sv_codec_encoder_tile(sir, m, max_memory, &need);
    if (tile < 0) return -1;
    if (need > (double)max_memory)
        return sv_fail("the encoder needs about %.0f MiB for this band even in tiles of %d voxels, more than the %.0f MiB "
                       "allowed (--max-memory)",
                       need / 1048576.0, SV_SNC_MIN_TILE, (double)max_memory / 1048576.0);
    int rc = sv_codec_input(sir, &in);
    if (!rc) rc = sv_snc_encode_tiled(be, m, &in, tile, v, counts, &tiles);
    sv_sparse_free(&in);
    if (rc) return -1;
    for (size_t i = 0; i < v->n * (size_t)v->c; i++) v->feats[i] *= gain[i % (size_t)v->c];
    if (st) st->net_s = sv_now() - t0, st->enc_tiles = tiles, st->enc_tile = tile;
    return 0;
}

_Static_assert(SV_SIRZ_FACE_RULE == SV_SNC_FACE_RULE && SV_SIRZ_CLOSE == SV_SNC_CLOSE && SV_SIRZ_SIX == SV_SNC_SIX &&
                   SV_SIRZ_ISLANDS == SV_SNC_ISLANDS,
               "a file's decoder flags are the decoder's");

/* Every file asks for the closing: it fills only the last corner of cubes the surface
 * crosses (27 watertight test meshes at K = 256, effort 0: 3 -> 6 decode watertight,
 * boundary edges fewer on 21, more on none, median 132 -> 125; surface Chamfer-L1 lower
 * on 19, higher on 2 by at most 0.06%) */
#define DEFAULT_FLAGS SV_SIRZ_CLOSE

/* How much further than the closest a decode with fewer holes may be and still win: a
 * watertight input should decode watertight (a level set with holes leaks when a tool
 * fills it). */
#define CLOSED_TOLERANCE 1.02

typedef struct count_try {
    double e;      /* surface Chamfer-L1 against the input band's surface */
    size_t holes;  /* boundary edges of the decoded surface */
    size_t counts[SV_SIRZ_MAX_STAGES];
    uint8_t flags; /* DEFAULT_FLAGS, with or without SV_SIRZ_FACE_RULE, SV_SIRZ_SIX and SV_SIRZ_ISLANDS */
    uint32_t digest;
    int a, b;      /* the multipliers' indices (effort_coarse, effort_fine) */
} count_try;

/* A tiled file's count search: every tile's counts scaled alike (rows: ntiles x stages,
 * the true counts in, the winner's out). */
typedef struct tiled_counts {
    long tile;
    int halo;
    size_t nt;
    size_t *rows;
} tiled_counts;

/* The winner of n tries: among those within CLOSED_TOLERANCE of the closest, the fewest
 * holes the input does not have (boundary edges beyond truth_holes, the input band's
 * own), then the closest; the first of equals. Independent of the order of the tries
 * but for exact ties. */
static const count_try *pick_try(const count_try *t, int n, size_t truth_holes)
{
    double e_min = INFINITY;
    for (int i = 0; i < n; i++)
        if (t[i].e < e_min) e_min = t[i].e;
    const count_try *w = NULL;
    for (int i = 0; i < n; i++) {
        if (!(t[i].e <= CLOSED_TOLERANCE * e_min)) continue;
        size_t h = t[i].holes > truth_holes ? t[i].holes : truth_holes;
        size_t hw = w ? (w->holes > truth_holes ? w->holes : truth_holes) : SIZE_MAX;
        if (!w || h < hw || (h == hw && t[i].e < w->e)) w = &t[i];
    }
    return w;
}

/* Decodes the latents yh with counts for each of nvar flag sets at once (the network is
 * shared up to the completion), measures each against truth and appends it to tries
 * (*nt of them). 0 or -1. */
static int try_counts(const sv_snc_model *m, const sv_nn_backend *be, const sv_sparse *yh, const size_t *counts,
                      const tiled_counts *tc, const size_t *rows, int nvar, const unsigned *variants,
                      const sv_eval_ref *truth, const sv_sir *sir, int a, int b, count_try *tries, int *nt)
{
    sv_sparse th[4] = {{0}};
    if (nvar > 4) return sv_fail("internal: %d decoder variants", nvar);
    int rc = 0;
    if (!tc) rc = sv_snc_decode_variants(be, m, yh, counts, nvar, variants, th, NULL);
    for (int f = 0; f < nvar; f++) {
        count_try *t = &tries[(*nt)++];
        memcpy(t->counts, counts, sizeof t->counts);
        t->flags = (uint8_t)variants[f], t->e = INFINITY, t->holes = SIZE_MAX, t->a = a, t->b = b;
        if (!rc && tc) rc = sv_snc_decode_tiled(be, m, yh, tc->tile, tc->halo, rows, tc->nt, variants[f], &th[f]);
        if (!rc) rc = decode_error(truth, &th[f], sir, &t->e, &t->holes);
        t->digest = sv_codec_digest(&th[f]);
        sv_sparse_free(&th[f]);
    }
    return rc;
}

/* The counts effort tries at multipliers a (levels >= 1) and b (level 0) from the true
 * counts of S levels (the top one capped by 8 nlat). */
static void scale_counts(const size_t *counts, size_t *tried, int S, size_t nlat, int effort, int a, int b)
{
    memcpy(tried, counts, (size_t)S * sizeof *tried);
    tried[0] = (size_t)nearbyint((double)counts[0] * effort_fine[effort][b]);
    for (int s = 1; s < S; s++) {
        tried[s] = (size_t)nearbyint((double)counts[s] * effort_coarse[effort][a]);
        size_t cap = 8 * (s + 1 < S ? tried[s + 1] : nlat);
        if (tried[s] > cap) tried[s] = cap;
    }
    if (tried[0] > 8 * tried[1]) tried[0] = 8 * tried[1];
}

/* Every tile's row of tc scaled at a, b into out (nt x S). */
static void scale_rows(const tiled_counts *tc, const size_t *true_rows, size_t *out, int S, int effort, int a, int b)
{
    for (size_t i = 0; i < tc->nt; i++)
        scale_counts(true_rows + i * (size_t)S, out + i * (size_t)S, S, SIZE_MAX / 16, effort, a, b);
}

/* Effort's search for the counts the decoder keeps and its flags: candidates around the
 * true counts, each decoded from the symbols with and without the face rule, measured
 * against sir's surface; pick_try chooses. Where the winner still has holes the input
 * does not, its counts are decoded with the 6-corner completion too (with and without
 * the face rule) and pick_try chooses again: both rules close CAD parts and continue open
 * and thin surfaces too far (benchmarks/PITS.md), and the second one is needed less often
 * (homer at K = 256, watertight after the first: 25.9 s instead of 36.7 s for decoding
 * every candidate 4 ways, on the loaded 2-core machine). Where holes still remain, the
 * winner is decoded once more with the island flip (one-pass files; FORMAT_sirz.md). */
static int search_counts(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, const float *igain,
                         const sv_sparse *v, const int32_t *sym, int effort, tiled_counts *tc, size_t *counts,
                         uint8_t *flags, uint32_t *digest)
{
    const int S = m->arch.stages;
    size_t *true_rows = NULL, *rows = NULL;
    if (tc) {
        true_rows = malloc(tc->nt * (size_t)S * sizeof *true_rows);
        rows = malloc(tc->nt * (size_t)S * sizeof *rows);
        if (!true_rows || !rows) return free(true_rows), free(rows), sv_fail("out of memory for %zu tiles", tc->nt);
        memcpy(true_rows, tc->rows, tc->nt * (size_t)S * sizeof *true_rows);
    }
    size_t count = v->n * (size_t)v->c;
    sv_sparse yh = {0};
    if (sv_sparse_alloc(&yh, v->n, v->c)) return -1;
    memcpy(yh.coords, v->coords, v->n * 3 * sizeof *v->coords);
    for (size_t i = 0; i < count; i++) yh.feats[i] = (float)sym[i] * igain[i % (size_t)v->c];
    static const unsigned first[2] = {DEFAULT_FLAGS, DEFAULT_FLAGS | SV_SNC_FACE_RULE};
    static const unsigned six[2] = {DEFAULT_FLAGS | SV_SNC_SIX, DEFAULT_FLAGS | SV_SNC_FACE_RULE | SV_SNC_SIX};
    count_try tries[4 * 3 * 2 + 2 + 1]; /* the candidates both ways, the 6-corner pair, the island flip */
    int nt = 0;
    sv_mesh tm = {0};
    sv_eval_opts eo = sv_eval_defaults();
    eo.samples = EFFORT_SAMPLES;
    sv_eval_ref *truth = NULL;
    sv_topology ttp = {0};
    int rc = sv_sir_mesh(sir, &tm) || sv_mesh_topology(&tm, &ttp) || !(truth = sv_eval_ref_new(&tm, &eo)) ? -1 : 0;
    sv_mesh_free(&tm);
    for (int a = 0; !rc && a < 4 && effort_coarse[effort][a] > 0; a++)
        for (int b = 0; !rc && b < 3 && effort_fine[effort][b] > 0; b++) {
            size_t tried[SV_SIRZ_MAX_STAGES];
            memcpy(tried, counts, sizeof tried);
            scale_counts(counts, tried, S, v->n, effort, a, b);
            if (tc) scale_rows(tc, true_rows, rows, S, effort, a, b);
            rc = try_counts(m, be, &yh, tried, tc, rows, 2, first, truth, sir, a, b, tries, &nt);
        }
    const count_try *w = rc ? NULL : pick_try(tries, nt, ttp.boundary_edges);
    if (w && w->holes > ttp.boundary_edges) {
        size_t best[SV_SIRZ_MAX_STAGES];
        memcpy(best, w->counts, sizeof best);
        if (tc) scale_rows(tc, true_rows, rows, S, effort, w->a, w->b);
        rc = try_counts(m, be, &yh, best, tc, rows, 2, six, truth, sir, w->a, w->b, tries, &nt);
        w = rc ? NULL : pick_try(tries, nt, ttp.boundary_edges);
    }
    if (w && !tc && w->holes > ttp.boundary_edges) { /* still holes: the island flip on the winner (one pass only) */
        size_t best[SV_SIRZ_MAX_STAGES];
        memcpy(best, w->counts, sizeof best);
        const unsigned isl[1] = {w->flags | SV_SNC_ISLANDS};
        rc = try_counts(m, be, &yh, best, NULL, NULL, 1, isl, truth, sir, w->a, w->b, tries, &nt);
        w = rc ? NULL : pick_try(tries, nt, ttp.boundary_edges);
    }
    sv_sparse_free(&yh);
    sv_eval_ref_free(truth);
    if (w) memcpy(counts, w->counts, sizeof w->counts), *flags = w->flags, *digest = w->digest;
    else *flags = DEFAULT_FLAGS; /* every decode empty: the true counts */
    if (w && tc) scale_rows(tc, true_rows, tc->rows, S, effort, w->a, w->b);
    free(true_rows), free(rows);
    return rc;
}

/* The halo a tiled file's decoder tiles get, in finest voxels: SIRVDB_DECODE_HALO (for
 * measuring), else SV_CODEC_DECODE_HALO. Far less than the decoder's reach (76) is enough: homer
 * at K = 512 in tiles of 128 (benchmarks/SCALE.md), surface Chamfer-L1 against one pass's
 * 2.1803e-4: halo 8 2.1756e-4, 20 2.1764e-4, 40 2.1848e-4, 76 2.1782e-4, all watertight
 * with the tile faces' closing (without it 6, 3, 3, 0 boundary edges), decode 7.2, 8.9,
 * 15.4, 37 s against 6.2 s in one pass: the halo's voxels are decoded again. */
static int decode_halo(void)
{
    const char *e = getenv("SIRVDB_DECODE_HALO");
    int h = e ? atoi(e) : SV_CODEC_DECODE_HALO;
    return h >= 0 && h <= 1020 ? h : SV_CODEC_DECODE_HALO;
}

/* The tile stream of a tiled file (FORMAT_sirz.md "Decoder tiles"): varints ntiles, the
 * band's voxel count, then every tile's S level counts. *nt, *total and (when rows is
 * not NULL, room for ntiles x S) the counts, each checked against the header's largest
 * (and 1 <= count). 0 or -1. */
static int parse_tiles(const sv_sirz *h, const char *what, size_t *nt, uint64_t *total, size_t *rows)
{
    const uint8_t *p = h->tiles;
    size_t n = h->tiles_len, k = 0, got;
    uint64_t v[2];
    for (int i = 0; i < 2; i++) {
        if (!(got = sv_get_varint(p + k, n - k, &v[i]))) return sv_fail("%s: truncated tile stream (corrupt file)", what);
        k += got;
    }
    /* every tile holds a latent; the band at most 8^S voxels a latent */
    if (v[0] < 1 || v[0] > h->nlatent || v[1] < 1 || v[1] > h->nlatent << (3 * h->stages))
        return sv_fail("%s: %llu tiles, %llu voxels for %llu latents (corrupt tile stream)", what,
                       (unsigned long long)v[0], (unsigned long long)v[1], (unsigned long long)h->nlatent);
    *nt = (size_t)v[0], *total = v[1];
    if (!rows) return 0;
    for (size_t t = 0; t < *nt; t++)
        for (int s = 0; s < h->stages; s++) {
            uint64_t c;
            if (!(got = sv_get_varint(p + k, n - k, &c)))
                return sv_fail("%s: truncated tile stream at tile %zu of %zu (corrupt file)", what, t, *nt);
            k += got;
            if (c < 1 || c > h->counts[s])
                return sv_fail("%s: tile %zu keeps %llu voxels at level %d, the header's largest is %llu (corrupt file)",
                               what, t, (unsigned long long)c, s, (unsigned long long)h->counts[s]);
            rows[t * (size_t)h->stages + s] = (size_t)c;
        }
    if (k != n) return sv_fail("%s: %zu trailing bytes in the tile stream (corrupt file)", what, n - k);
    return 0;
}

int sv_codec_tile_rows(const sv_sirz *h, const sv_sparse *y_hat, const sv_snc_arch *a, const char *what,
                       size_t **rows, size_t *ntiles)
{
    *rows = NULL, *ntiles = 0;
    size_t nt = 0, present = 0;
    uint64_t total = 0;
    if (!h->tile_shift) return sv_fail("%s: not a tiled file", what);
    if (parse_tiles(h, what, &nt, &total, NULL)) return -1;
    if (sv_snc_decode_tiles(y_hat, a, 1L << h->tile_shift, h->tile_halo << h->stages, &present, NULL))
        return sv_fail("%s: %s", what, sv_last_error());
    if (present != nt)
        return sv_fail("%s: %zu tiles hold latents, the tile stream has %zu (corrupt file)", what, present, nt);
    size_t *r = malloc(nt * (size_t)h->stages * sizeof *r);
    if (!r) return sv_fail("out of memory for %zu tiles", nt);
    if (parse_tiles(h, what, &nt, &total, r)) return free(r), -1;
    *rows = r, *ntiles = nt;
    return 0;
}

/* The tile stream of rows (nt x S level counts) for a band of total voxels into *ts (*tn
 * bytes, malloc'd; the previous one freed), the largest counts into h->counts. 0 or -1. */
static int write_tiles(const size_t *rows, size_t nt, size_t total, int S, sv_sirz *h, uint8_t **ts, size_t *tn)
{
    free(*ts), *ts = NULL, *tn = 0;
    uint8_t *b = malloc(20 + nt * (size_t)S * 10);
    if (!b) return sv_fail("out of memory for %zu tiles", nt);
    size_t k = sv_put_varint(b, nt);
    k += sv_put_varint(b + k, total);
    for (int s = 0; s < S; s++) h->counts[s] = 0;
    for (size_t i = 0; i < nt * (size_t)S; i++) {
        k += sv_put_varint(b + k, rows[i]);
        if (rows[i] > h->counts[i % (size_t)S]) h->counts[i % (size_t)S] = rows[i];
    }
    *ts = b, *tn = k;
    h->tiles = b, h->tiles_len = k;
    return 0;
}

/* The true counts of tiles of `tile` over sir's band (sv_snc_tile_counts, h's halo) into
 * *rows (malloc'd, *nt tiles) and their stream (write_tiles). 0 or -1. */
static int pack_tiles(const sv_sir *sir, const sv_snc_arch *a, long tile, sv_sirz *h, uint8_t **ts, size_t *tn,
                      size_t **rows, size_t *nt)
{
    free(*rows), *rows = NULL;
    if (sv_snc_tile_counts(sir->ijk, sir->n, a, tile, h->tile_halo << a->stages, rows, nt)) return -1;
    return write_tiles(*rows, *nt, sir->n, a->stages, h, ts, tn);
}

/* The largest decoder tile (a power of two from the grid's down to SV_SNC_MIN_TILE) whose
 * decode fits max_memory by sv_codec_decode_memory, its rows and stream as pack_tiles; -1
 * when none does (*need_out: what the smallest needs). */
static long fit_decode_tile(const sv_sir *sir, const sv_snc_arch *a, size_t max_memory, sv_sirz *h, uint8_t **ts,
                            size_t *tn, size_t **rows, size_t *nt, double *need_out)
{
    long tile = SV_SNC_MIN_TILE;
    while (tile < sir->res) tile *= 2;
    double need = 0.0;
    for (tile /= 2; tile >= SV_SNC_MIN_TILE; tile /= 2) {
        int shift = 0;
        while ((1L << shift) < tile) shift++;
        h->tile_shift = (uint8_t)shift;
        if (pack_tiles(sir, a, tile, h, ts, tn, rows, nt)) return -1;
        need = sv_codec_decode_memory(h);
        if (need <= (double)max_memory) return tile;
    }
    free(*ts), *ts = NULL, free(*rows), *rows = NULL;
    h->tile_shift = 0, h->tiles = NULL, h->tiles_len = 0;
    *need_out = need;
    return sv_fail("decoding this file needs about %.0f MiB even in tiles of %d voxels, more than the %.0f MiB "
                   "allowed (--max-memory)", need / 1048576.0, SV_SNC_MIN_TILE, (double)max_memory / 1048576.0);
}

int sv_codec_pack(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                  const sv_sparse *v, const size_t true_counts[SV_SIRZ_MAX_STAGES], int effort, size_t max_memory,
                  size_t decode_memory, long decode_tile, uint8_t **out, size_t *out_n, sv_codec_stats *st)
{
    *out = NULL, *out_n = 0;
    if (effort < 0 || effort > SV_CODEC_MAX_EFFORT) return sv_fail("effort %d outside 0..%d", effort, SV_CODEC_MAX_EFFORT);
    if (m->arch.stages > SV_SIRZ_MAX_STAGES || v->c != m->arch.width) return sv_fail("latents do not fit the model");
    uint32_t field;
    float gain[SV_SNC_MAX_WIDTH], igain[SV_SNC_MAX_WIDTH];
    if (rate_position(m, rate, &field, gain, igain)) return -1;
    size_t count = v->n * (size_t)v->c, counts[SV_SIRZ_MAX_STAGES];
    memcpy(counts, true_counts, sizeof counts);
    int32_t *sym = malloc((count ? count : 1) * sizeof *sym);
    uint8_t *cs = NULL, *fs = NULL, *ts = NULL;
    size_t cl = 0, fl = 0, tl = 0, ntiles = 0, *rows = NULL;
    int rc = -1;
    double t0 = sv_now();
    if (!max_memory) max_memory = sv_codec_default_max_memory();
    sv_sirz h = {0};
    h.res = sir->res, h.band = sir->band, h.scale = sir->norm.scale, h.stages = m->arch.stages;
    h.nlatent = v->n;
    for (int s = 0; s < h.stages; s++) h.counts[s] = counts[s];
    h.tile_halo = (uint8_t)(decode_halo() >> h.stages);
    /* the file's decoder may be a smaller machine than this encoder's */
    const size_t budget = decode_memory ? decode_memory
                          : max_memory < SV_CODEC_FILE_DECODE_MEMORY ? max_memory : SV_CODEC_FILE_DECODE_MEMORY;
    const int one_pass = decode_tile == 0 ||
                         (decode_tile == SV_CODEC_TILE_AUTO && sv_codec_decode_memory(&h) <= (double)budget);
    long tile = one_pass ? 0 : decode_tile;
    if (tile > 0) {
        int shift = 0;
        while ((1L << shift) < tile) shift++;
        if ((1L << shift) != tile || shift < SV_SIRZ_MIN_TILE_SHIFT || shift > SV_SIRZ_MAX_TILE_SHIFT) {
            sv_fail("decoder tile %ld: not a power of two in %d..%d", tile, 1 << SV_SIRZ_MIN_TILE_SHIFT,
                    1 << SV_SIRZ_MAX_TILE_SHIFT);
            goto done;
        }
        h.tile_shift = (uint8_t)shift;
        if (pack_tiles(sir, &m->arch, tile, &h, &ts, &tl, &rows, &ntiles)) goto done;
    } else if (!one_pass) {
        /* within the 2 GiB a file asks by default, else (a band whose output alone needs
         * more) within max_memory, in one pass if that fits */
        double need = 0.0;
        tile = fit_decode_tile(sir, &m->arch, budget, &h, &ts, &tl, &rows, &ntiles, &need);
        if (tile < 0 && !decode_memory && budget < max_memory) {
            h.tile_shift = 0;
            for (int s = 0; s < h.stages; s++) h.counts[s] = counts[s];
            tile = sv_codec_decode_memory(&h) <= (double)max_memory
                       ? 0
                       : fit_decode_tile(sir, &m->arch, max_memory, &h, &ts, &tl, &rows, &ntiles, &need);
        }
        if (tile < 0) {
            if (st) st->dec_need = need;
            goto done;
        }
    }
    if (!sym) { sv_fail("out of memory"); goto done; }
    for (size_t i = 0; i < count; i++) sym[i] = sv_codec_symbol(v->feats[i]);
    if (sv_octree_encode(v->coords, v->n, &cs, &cl) || sv_latent_encode(m, SV_LATENT_CONTEXT, v->coords, sym, v->n, &fs, &fl)) goto done;
    double t1 = sv_now();
    uint32_t digest = 0;
    uint8_t flags = DEFAULT_FLAGS;
    tiled_counts tc = {tile, h.tile_halo << h.stages, ntiles, rows};
    if (effort > 0 && m->arch.stages >= 2 &&
        (search_counts(sir, m, be, igain, v, sym, effort, tile ? &tc : NULL, counts, &flags, &digest) ||
         (tile && write_tiles(rows, ntiles, sir->n, h.stages, &h, &ts, &tl))))
        goto done;
    memcpy(h.model_id, m->id, 32);
    memcpy(h.center, sir->norm.center, sizeof h.center);
    h.rate = field;
    h.flags = flags;
    if (!tile)
        for (int s = 0; s < h.stages; s++) h.counts[s] = counts[s];
    h.coords = cs, h.coords_len = cl, h.feats = fs, h.feats_len = fl, h.tiles = ts, h.tiles_len = tl;
    if (sv_sirz_pack(&h, out, out_n)) goto done;
    if (st) {
        st->dec_tile = tile, st->dec_tiles = ntiles;
        st->voxels = sir->n, st->latents = v->n, st->coords_bytes = cl, st->feats_bytes = fl;
        st->file_bytes = *out_n, st->coding_s = t1 - t0, st->search_s = sv_now() - t1;
        st->decoded_digest = digest;
    }
    rc = 0;
done:
    free(sym), free(cs), free(fs), free(ts), free(rows);
    return rc;
}

uint32_t sv_codec_digest(const sv_sparse *t)
{
    uint32_t a = sv_crc32((const uint8_t *)t->coords, t->n * 3 * sizeof *t->coords);
    uint32_t b = sv_crc32((const uint8_t *)t->feats, t->n * (size_t)t->c * sizeof *t->feats);
    return a ^ (b << 1 | b >> 31);
}

int sv_codec_gains(const sv_snc_model *m, double rate, float *gain, float *igain)
{
    uint32_t field;
    return rate_position(m, rate, &field, gain, igain);
}

int32_t sv_codec_symbol(float v)
{
    float r = nearbyintf(v); /* ties to even */
    return !(r >= -SV_LATENT_MAX) ? -SV_LATENT_MAX : r > SV_LATENT_MAX ? SV_LATENT_MAX : (int32_t)r;
}

int sv_codec_encode_with(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                         int effort, size_t max_memory, size_t decode_memory, sv_codec_latents_fn change, void *user,
                         uint8_t **out, size_t *out_n, sv_codec_stats *st)
{
    *out = NULL, *out_n = 0;
    if (effort < 0 || effort > SV_CODEC_MAX_EFFORT) return sv_fail("effort %d outside 0..%d", effort, SV_CODEC_MAX_EFFORT);
    sv_codec_stats local;
    if (!st) st = &local;
    memset(st, 0, sizeof *st);
    sv_sparse v = {0};
    size_t counts[SV_SIRZ_MAX_STAGES];
    sv_codec_stats an = {0};
    if (sv_codec_analyse(sir, m, be, rate, max_memory, &v, counts, &an)) return -1;
    double t0 = sv_now();
    int rc = (change && change(user, &v)) ||
                     sv_codec_pack(sir, m, be, rate, &v, counts, effort, max_memory, decode_memory, SV_CODEC_TILE_AUTO, out,
                                   out_n, st)
                 ? -1
                 : 0;
    st->net_s = an.net_s, st->enc_tiles = an.enc_tiles, st->enc_tile = an.enc_tile;
    st->search_s = sv_now() - t0 - st->coding_s;
    sv_sparse_free(&v);
    return rc;
}

int sv_codec_encode_effort(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                           int effort, uint8_t **out, size_t *out_n, sv_codec_stats *st)
{
    return sv_codec_encode_with(sir, m, be, rate, effort, 0, 0, NULL, NULL, out, out_n, st);
}

static void hex(const uint8_t id[32], char out[17]) /* the first 8 bytes suffice to tell */
{
    static const char d[] = "0123456789abcdef";
    for (int k = 0; k < 8; k++) out[2 * k] = d[id[k] >> 4], out[2 * k + 1] = d[id[k] & 15];
    out[16] = 0;
}

int sv_codec_decode_latents(const uint8_t *buf, size_t n, const char *what,
                            const sv_snc_model *m, sv_sirz *h, sv_sparse *y_hat,
                            size_t *counts, sv_codec_stats *st)
{
    return sv_codec_decode_latents_ref(buf, n, what, m, NULL, NULL, h, y_hat, counts, st);
}

int sv_codec_decode_latents_ref(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                                const sv_latent_frame *ref, sv_latent_frame *keep, sv_sirz *h, sv_sparse *y_hat,
                                size_t *counts, sv_codec_stats *st)
{
    memset(y_hat, 0, sizeof *y_hat);
    if (keep) memset(keep, 0, sizeof *keep);
    if (sv_sirz_parse(buf, n, what, h)) return -1;
    if (!sv_sirz_names_model(h, m->id)) {
        char a[17], b[17];
        hex(h->model_id, a), hex(m->id, b);
        return sv_fail("%s: made with model %s..., not with this model (%s...); pass the right one "
                       "with --model", what, a, b);
    }
    if (h->stages != m->arch.stages) return sv_fail("%s: %d stages, the model has %d", what, h->stages, m->arch.stages);
    float igain[SV_SNC_MAX_WIDTH];
    if (m->arch.width > SV_SNC_MAX_WIDTH ||
        (uint64_t)h->rate > (uint64_t)(m->nrates > 0 ? m->nrates - 1 : 0) * SV_SIRZ_RATE_ONE ||
        sv_snc_rate_gains(m, sv_codec_rate_of(h->rate), NULL, igain))
        return sv_fail("%s: rate position %g outside the model's range (corrupt file)", what,
                       sv_codec_rate_of(h->rate));
    /* the feature stream must be able to hold nlatent voxels before they are allocated */
    double minbits = sv_latent_min_bits(m, sv_sirz_feature_coding(h));
    if (ref && sv_sirz_feature_coding(h) != SV_LATENT_CONTEXT)
        return sv_fail("%s: a frame predicted from the one before must have the context coding (corrupt file)", what);
    if ((double)h->nlatent * minbits > 8.0 * (double)h->feats_len + 64.0)
        return sv_fail("%s: %llu latents cannot fit a %zu-byte feature stream (corrupt file)", what,
                       (unsigned long long)h->nlatent, h->feats_len);
    int32_t *coords = NULL, *sym = NULL;
    size_t nc = 0;
    double t0 = sv_now();
    if (ref ? sv_octree_decode_ref(h->coords, h->coords_len, (size_t)h->nlatent, ref->coords, ref->n, &coords, &nc)
            : sv_octree_decode(h->coords, h->coords_len, (size_t)h->nlatent, &coords, &nc))
        return sv_fail("%s: %s", what, sv_last_error());
    int rc = -1;
    int64_t side = sv_sirz_latent_side(h);
    if (nc != h->nlatent) {
        sv_fail("%s: %zu latent coordinates, the header says %llu (corrupt file)", what, nc,
                (unsigned long long)h->nlatent);
        goto done;
    }
    for (size_t i = 0; i < 3 * nc; i++)
        if (coords[i] >= side) {
            sv_fail("%s: latent coordinate %d outside the %lld^3 grid (corrupt file)", what, coords[i], (long long)side);
            goto done;
        }
    int w = m->arch.width;
    sym = malloc(nc * (size_t)w * sizeof *sym);
    if (!sym) { sv_fail("out of memory for %zu latents", nc); goto done; }
    if (ref ? sv_latent_decode_ref(m, ref, coords, h->feats, h->feats_len, nc, sym)
            : sv_latent_decode(m, sv_sirz_feature_coding(h), coords, h->feats, h->feats_len, nc, sym)) {
        sv_fail("%s: %s", what, sv_last_error());
        goto done;
    }
    if (sv_sparse_alloc(y_hat, nc, w)) goto done;
    memcpy(y_hat->coords, coords, nc * 3 * sizeof *coords);
    for (size_t i = 0; i < nc * (size_t)w; i++) y_hat->feats[i] = (float)sym[i] * igain[i % (size_t)w];
    for (int s = 0; s < h->stages; s++) counts[s] = (size_t)h->counts[s];
    if (st) st->latents = nc, st->coords_bytes = h->coords_len, st->feats_bytes = h->feats_len,
        st->file_bytes = n, st->coding_s = sv_now() - t0;
    rc = 0;
    if (keep) keep->coords = coords, keep->sym = sym, keep->n = nc, coords = NULL, sym = NULL;
done:
    free(coords), free(sym);
    if (rc) sv_sparse_free(y_hat);
    return rc;
}

int sv_codec_predict(const uint8_t *img, size_t n, const char *what, const sv_snc_model *m,
                     const sv_latent_frame *ref, sv_latent_frame *keep, uint8_t **out, size_t *out_n)
{
    *out = NULL, *out_n = 0;
    sv_sirz h;
    sv_sparse y;
    size_t counts[SV_SIRZ_MAX_STAGES];
    if (sv_codec_decode_latents_ref(img, n, what, m, NULL, keep, &h, &y, counts, NULL)) return -1;
    sv_sparse_free(&y);
    if (!ref || sv_sirz_feature_coding(&h) != SV_LATENT_CONTEXT) return 0;
    uint8_t *fs = NULL, *cs = NULL;
    size_t fl = 0, cl = 0;
    int rc = sv_latent_encode_ref(m, ref, keep->coords, keep->sym, keep->n, &fs, &fl) ||
             sv_octree_encode_ref(keep->coords, keep->n, ref->coords, ref->n, &cs, &cl);
    if (!rc && fl + cl < h.feats_len + h.coords_len) { /* else the frame's own coding it stays */
        h.feats = fs, h.feats_len = fl, h.coords = cs, h.coords_len = cl, h.version = 0;
        rc = sv_sirz_pack(&h, out, out_n);
    }
    free(cs);
    free(fs);
    if (rc) sv_latent_frame_free(keep);
    return rc;
}

/* Bytes per candidate voxel (as sv_codec_decode_memory counts them) and the process's
 * base: peak RSS 218 MiB for homer at K = 256 and 5.66 GiB for the helical gear (hires) at
 * K = 1024 (OpenCL on PoCL, version 5 files) fit 117 MiB + 230 bytes each; with room. The
 * 640 used before, from homer alone, put that gear's decode at 15.6 GiB and refused it. */
#define DECODE_BYTES_PER_CANDIDATE 320.0
#define DECODE_BASE_BYTES (128.0 * 1048576.0)
#define DECODE_COMPLETION_SLACK 1.25 /* the surface completion's extra finest candidates */

/* A tiled decode's merged output per voxel: the tiles' voxels (coordinates and value), their
 * canonical sort and the SIR they become, with room. */
#define DECODE_OUTPUT_BYTES_PER_VOXEL 64.0

/* The estimate for lat latents in one pass (a tile's widened box, or the whole file) and,
 * tiled, the merged output of total voxels. */
static double decode_memory(const sv_sirz *h, double lat, double total)
{
    /* each level's candidates are 8 per voxel kept one level coarser */
    double cand = 8.0 * lat, peak = cand;
    for (int s = h->stages - 1; s >= 1; s--) {
        cand = 8.0 * (double)h->counts[s] * (s == 1 ? DECODE_COMPLETION_SLACK : 1.0);
        if (cand > peak) peak = cand;
    }
    double out = DECODE_OUTPUT_BYTES_PER_VOXEL * DECODE_COMPLETION_SLACK * total;
    return DECODE_BASE_BYTES + DECODE_BYTES_PER_CANDIDATE * (peak + 8.0 * lat) + out;
}

double sv_codec_decode_memory(const sv_sirz *h)
{
    /* an honest tile's latents are at most its coarsest level's count (every latent has a
     * child there); the decode checks the densest tile's true count again */
    size_t nt = 0;
    uint64_t total = 0;
    if (h->tile_shift && !parse_tiles(h, "", &nt, &total, NULL))
        return decode_memory(h, (double)h->counts[h->stages - 1], (double)total);
    return decode_memory(h, (double)h->nlatent, 0.0);
}

size_t sv_codec_default_max_memory(void)
{
    long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
    if (pages <= 0 || page <= 0) return (size_t)4 << 30;
    return (size_t)((double)pages * (double)page / 2.0);
}

int sv_codec_check_memory(const uint8_t *buf, size_t n, const char *what, size_t max_memory)
{
    sv_sirz h;
    if (sv_sirz_parse(buf, n, what, &h)) return -1;
    if (!max_memory) max_memory = sv_codec_default_max_memory();
    double need = sv_codec_decode_memory(&h);
    if (need > (double)max_memory)
        return sv_fail("%s: decoding needs about %.0f MiB (%llu latents, %llu voxels at stride 2, %llu at stride 1), "
                       "more than the %.0f MiB allowed (--max-memory)",
                       what, need / 1048576.0, (unsigned long long)h.nlatent,
                       (unsigned long long)(h.stages > 1 ? h.counts[1] : 0), (unsigned long long)h.counts[0],
                       (double)max_memory / 1048576.0);
    return 0;
}

int sv_codec_decode(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                    const sv_nn_backend *be, size_t max_memory, sv_sir *out, sv_codec_stats *st,
                    sv_sparse *kept_levels)
{
    return sv_codec_decode_ref(buf, n, what, m, be, max_memory, NULL, NULL, out, st, kept_levels);
}

int sv_codec_decode_ref(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                        const sv_nn_backend *be, size_t max_memory, const sv_latent_frame *ref, sv_latent_frame *keep,
                        sv_sir *out, sv_codec_stats *st, sv_sparse *kept_levels)
{
    memset(out, 0, sizeof *out);
    if (keep) memset(keep, 0, sizeof *keep);
    sv_codec_stats local;
    if (!st) st = &local;
    memset(st, 0, sizeof *st);
    sv_sirz h;
    sv_sparse y = {0}, t = {0};
    size_t counts[SV_SIRZ_MAX_STAGES];
    if (sv_codec_check_memory(buf, n, what, max_memory)) return -1;
    if (sv_sirz_parse(buf, n, what, &h)) return -1;
    if (!max_memory) max_memory = sv_codec_default_max_memory();
    double need;
    if (h.tile_shift && kept_levels) return sv_fail("%s: a tiled file: the decoder's levels are not kept", what);
    if (sv_codec_decode_latents_ref(buf, n, what, m, ref, keep, &h, &y, counts, st)) return -1;
    double t0 = sv_now();
    int rc;
    if (h.tile_shift) {
        size_t nt = 0, *rows = NULL;
        size_t densest = 0, present = 0;
        uint64_t total = 0;
        rc = sv_codec_tile_rows(&h, &y, &m->arch, what, &rows, &nt) ||
                     sv_snc_decode_tiles(&y, &m->arch, 1L << h.tile_shift, h.tile_halo << h.stages, &present, &densest) ||
                     parse_tiles(&h, what, &present, &total, NULL)
                 ? -1
                 : 0;
        need = decode_memory(&h, (double)densest, (double)total);
        if (!rc && need > (double)max_memory)
            rc = sv_fail("%s: decoding needs about %.0f MiB (tiles of %d with up to %zu latents), more than the %.0f MiB "
                         "allowed (--max-memory)",
                         what, need / 1048576.0, 1 << h.tile_shift, densest, (double)max_memory / 1048576.0);
        if (!rc && sv_snc_decode_tiled(be, m, &y, 1L << h.tile_shift, h.tile_halo << h.stages, rows, nt, h.flags, &t))
            rc = sv_fail("%s: %s", what, sv_last_error());
        free(rows);
        st->dec_tile = 1L << h.tile_shift, st->dec_tiles = nt;
    } else {
        rc = sv_snc_decode(be, m, &y, counts, h.flags, &t, kept_levels);
    }
    sv_sparse_free(&y);
    if (rc) {
        if (keep) sv_latent_frame_free(keep);
        return -1;
    }
    st->net_s = sv_now() - t0;
    st->decoded_digest = sv_codec_digest(&t);
    /* keep the voxels inside the grid (Up may create children past K - 1) */
    out->res = h.res, out->band = h.band, out->norm.scale = h.scale;
    memcpy(out->norm.center, h.center, sizeof h.center);
    out->ijk = malloc((t.n ? t.n : 1) * 3 * sizeof *out->ijk);
    out->dist = malloc((t.n ? t.n : 1) * sizeof *out->dist);
    if (!out->ijk || !out->dist) {
        sv_sparse_free(&t);
        sv_sir_free(out);
        if (keep) sv_latent_frame_free(keep);
        return sv_fail("out of memory for %zu voxels", t.n);
    }
    double tau = sv_sir_tau(h.res, h.band);
    size_t k = 0;
    for (size_t i = 0; i < t.n; i++) {
        const int32_t *c = t.coords + 3 * i;
        if (c[0] >= h.res || c[1] >= h.res || c[2] >= h.res) continue;
        memcpy(out->ijk + 3 * k, c, 3 * sizeof *c);
        double v = t.feats[i];
        out->dist[k++] = (float)((v < -1.0 ? -1.0 : v > 1.0 ? 1.0 : v) * tau);
    }
    out->n = k;
    st->voxels = k;
    sv_sparse_free(&t);
    return 0;
}

int sv_codec_file_error(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                        const sv_nn_backend *be, const sv_eval_ref *ref, double *err)
{
    sv_sir dec = {0};
    sv_mesh test = {0};
    sv_metrics met;
    int rc = sv_codec_decode(buf, n, what, m, be, 0, &dec, NULL, NULL);
    if (!rc) rc = sv_sir_mesh(&dec, &test);
    *err = INFINITY;
    if (!rc && test.nfaces > 0) rc = sv_eval_test(ref, &test, &met); /* an empty surface is infinitely far */
    if (!rc && test.nfaces > 0) *err = met.surface_chamfer_l1;
    sv_sir_free(&dec), sv_mesh_free(&test);
    return rc;
}

/* Voxels common to two coordinate lists, both in canonical (lexicographic) order. */
static size_t common_voxels(const int32_t *a, size_t na, const int32_t *b, size_t nb)
{
    size_t i = 0, j = 0, common = 0;
    while (i < na && j < nb) {
        int c = 0;
        for (int d = 0; d < 3 && !c; d++) c = a[3 * i + d] < b[3 * j + d] ? -1 : a[3 * i + d] > b[3 * j + d];
        if (c <= 0) i++;
        if (c >= 0) j++;
        common += c == 0;
    }
    return common;
}

int sv_codec_kept_share(const sv_sir *sir, const sv_sparse *kept, int stages, double *share)
{
    int32_t *level = NULL;
    size_t n = sir->n;
    const int32_t *truth = sir->ijk;
    for (int s = 0; s < stages; s++) {
        if (s > 0) {
            int32_t *coarse = NULL, *map = NULL;
            size_t nc = 0;
            int rc = sv_down_map(truth, n, &coarse, &nc, &map);
            free(map);
            free(level);
            if (rc) return -1;
            truth = level = coarse, n = nc;
        }
        if (n) share[s] += (double)common_voxels(truth, n, kept[s].coords, kept[s].n) / (double)n;
    }
    free(level);
    return 0;
}
