#include "codec.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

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
    double t0 = sv_now();
    if (!max_memory) max_memory = sv_codec_default_max_memory();
    const double fixed = ENCODE_BASE_BYTES + ENCODE_FIXED_BYTES_PER_VOXEL * (double)sir->n, room = (double)max_memory - fixed;
    size_t max_voxels = room > 0.0 ? (size_t)(room / ENCODE_BYTES_PER_VOXEL) : 0;
    long tile = 0;
    int tiles = 1;
    size_t densest = 0;
    int rc = sv_codec_input(sir, &in);
    if (!rc && (tile = sv_snc_encode_tile(&in, &m->arch, max_voxels, &densest)) < 0)
        rc = sv_fail("the encoder needs about %.0f MiB for this band even in tiles of %d voxels, more than the %.0f MiB "
                     "allowed (--max-memory)",
                     (fixed + ENCODE_BYTES_PER_VOXEL * (double)densest) / 1048576.0,
                     SV_SNC_MIN_TILE, (double)max_memory / 1048576.0);
    if (!rc) rc = sv_snc_encode_tiled(be, m, &in, tile, v, counts, &tiles);
    sv_sparse_free(&in);
    if (rc) return -1;
    for (size_t i = 0; i < v->n * (size_t)v->c; i++) v->feats[i] *= gain[i % (size_t)v->c];
    if (st) st->net_s = sv_now() - t0, st->enc_tiles = tiles, st->enc_tile = tile;
    return 0;
}

_Static_assert(SV_SIRZ_FACE_RULE == SV_SNC_FACE_RULE && SV_SIRZ_CLOSE == SV_SNC_CLOSE && SV_SIRZ_SIX == SV_SNC_SIX,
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
    uint8_t flags; /* DEFAULT_FLAGS, with or without SV_SIRZ_FACE_RULE and SV_SIRZ_SIX */
    uint32_t digest;
} count_try;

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
                      int nvar, const unsigned *variants, const sv_eval_ref *truth, const sv_sir *sir,
                      count_try *tries, int *nt)
{
    sv_sparse th[4] = {{0}};
    if (nvar > 4) return sv_fail("internal: %d decoder variants", nvar);
    int rc = sv_snc_decode_variants(be, m, yh, counts, nvar, variants, th, NULL);
    for (int f = 0; f < nvar; f++) {
        count_try *t = &tries[(*nt)++];
        memcpy(t->counts, counts, sizeof t->counts);
        t->flags = (uint8_t)variants[f], t->e = INFINITY, t->holes = SIZE_MAX;
        if (!rc) rc = decode_error(truth, &th[f], sir, &t->e, &t->holes);
        t->digest = sv_codec_digest(&th[f]);
        sv_sparse_free(&th[f]);
    }
    return rc;
}

/* Effort's search for the counts the decoder keeps and its flags: candidates around the
 * true counts, each decoded from the symbols with and without the face rule, measured
 * against sir's surface; pick_try chooses. Where the winner still has holes the input
 * does not, its counts are decoded with the 6-corner completion too (with and without
 * the face rule) and pick_try chooses again: both rules close CAD parts and continue open
 * and thin surfaces too far (benchmarks/PITS.md), and the second one is needed less often
 * (homer at K = 256, watertight after the first: 25.9 s instead of 36.7 s for decoding
 * every candidate 4 ways, on the loaded 2-core machine). */
static int search_counts(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, const float *igain,
                         const sv_sparse *v, const int32_t *sym, int effort, size_t *counts, uint8_t *flags,
                         uint32_t *digest)
{
    size_t count = v->n * (size_t)v->c;
    sv_sparse yh = {0};
    if (sv_sparse_alloc(&yh, v->n, v->c)) return -1;
    memcpy(yh.coords, v->coords, v->n * 3 * sizeof *v->coords);
    for (size_t i = 0; i < count; i++) yh.feats[i] = (float)sym[i] * igain[i % (size_t)v->c];
    static const unsigned first[2] = {DEFAULT_FLAGS, DEFAULT_FLAGS | SV_SNC_FACE_RULE};
    static const unsigned six[2] = {DEFAULT_FLAGS | SV_SNC_SIX, DEFAULT_FLAGS | SV_SNC_FACE_RULE | SV_SNC_SIX};
    count_try tries[4 * 3 * 2 + 2];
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
            tried[0] = (size_t)nearbyint((double)counts[0] * effort_fine[effort][b]);
            for (int s = 1; s < m->arch.stages; s++) {
                tried[s] = (size_t)nearbyint((double)counts[s] * effort_coarse[effort][a]);
                size_t cap = 8 * (s + 1 < m->arch.stages ? tried[s + 1] : v->n);
                if (tried[s] > cap) tried[s] = cap;
            }
            if (tried[0] > 8 * tried[1]) tried[0] = 8 * tried[1];
            rc = try_counts(m, be, &yh, tried, 2, first, truth, sir, tries, &nt);
        }
    const count_try *w = rc ? NULL : pick_try(tries, nt, ttp.boundary_edges);
    if (w && w->holes > ttp.boundary_edges) {
        size_t best[SV_SIRZ_MAX_STAGES];
        memcpy(best, w->counts, sizeof best);
        rc = try_counts(m, be, &yh, best, 2, six, truth, sir, tries, &nt);
        w = rc ? NULL : pick_try(tries, nt, ttp.boundary_edges);
    }
    sv_sparse_free(&yh);
    sv_eval_ref_free(truth);
    if (w) memcpy(counts, w->counts, sizeof w->counts), *flags = w->flags, *digest = w->digest;
    else *flags = DEFAULT_FLAGS; /* every decode empty: the true counts */
    return rc;
}

int sv_codec_pack(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                  const sv_sparse *v, const size_t true_counts[SV_SIRZ_MAX_STAGES], int effort, uint8_t **out,
                  size_t *out_n, sv_codec_stats *st)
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
    uint8_t *cs = NULL, *fs = NULL;
    size_t cl = 0, fl = 0;
    int rc = -1;
    double t0 = sv_now();
    if (!sym) { sv_fail("out of memory"); goto done; }
    for (size_t i = 0; i < count; i++) sym[i] = sv_codec_symbol(v->feats[i]);
    if (sv_octree_encode(v->coords, v->n, &cs, &cl) || sv_latent_encode(m, SV_LATENT_CONTEXT, v->coords, sym, v->n, &fs, &fl)) goto done;
    double t1 = sv_now();
    uint32_t digest = 0;
    uint8_t flags = DEFAULT_FLAGS;
    if (effort > 0 && m->arch.stages >= 2 &&
        search_counts(sir, m, be, igain, v, sym, effort, counts, &flags, &digest))
        goto done;
    sv_sirz h = {0};
    memcpy(h.model_id, m->id, 32);
    h.res = sir->res, h.band = sir->band, h.scale = sir->norm.scale, h.stages = m->arch.stages;
    memcpy(h.center, sir->norm.center, sizeof h.center);
    h.nlatent = v->n;
    h.rate = field;
    h.flags = flags;
    for (int s = 0; s < h.stages; s++) h.counts[s] = counts[s];
    h.coords = cs, h.coords_len = cl, h.feats = fs, h.feats_len = fl;
    if (sv_sirz_pack(&h, out, out_n)) goto done;
    if (st) {
        st->voxels = sir->n, st->latents = v->n, st->coords_bytes = cl, st->feats_bytes = fl;
        st->file_bytes = *out_n, st->coding_s = t1 - t0, st->search_s = sv_now() - t1;
        st->decoded_digest = digest;
    }
    rc = 0;
done:
    free(sym), free(cs), free(fs);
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
                         int effort, size_t max_memory, sv_codec_latents_fn change, void *user, uint8_t **out,
                         size_t *out_n, sv_codec_stats *st)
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
    int rc = (change && change(user, &v)) || sv_codec_pack(sir, m, be, rate, &v, counts, effort, out, out_n, st) ? -1 : 0;
    st->net_s = an.net_s, st->enc_tiles = an.enc_tiles, st->enc_tile = an.enc_tile;
    st->search_s = sv_now() - t0 - st->coding_s;
    sv_sparse_free(&v);
    return rc;
}

int sv_codec_encode_effort(const sv_sir *sir, const sv_snc_model *m, const sv_nn_backend *be, double rate,
                           int effort, uint8_t **out, size_t *out_n, sv_codec_stats *st)
{
    return sv_codec_encode_with(sir, m, be, rate, effort, 0, NULL, NULL, out, out_n, st);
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
    memset(y_hat, 0, sizeof *y_hat);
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
    if ((double)h->nlatent * minbits > 8.0 * (double)h->feats_len + 64.0)
        return sv_fail("%s: %llu latents cannot fit a %zu-byte feature stream (corrupt file)", what,
                       (unsigned long long)h->nlatent, h->feats_len);
    int32_t *coords = NULL, *sym = NULL;
    size_t nc = 0;
    double t0 = sv_now();
    if (sv_octree_decode(h->coords, h->coords_len, (size_t)h->nlatent, &coords, &nc))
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
    if (sv_latent_decode(m, sv_sirz_feature_coding(h), coords, h->feats, h->feats_len, nc, sym)) {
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
done:
    free(coords), free(sym);
    if (rc) sv_sparse_free(y_hat);
    return rc;
}

/* Bytes per candidate voxel (as sv_codec_decode_memory counts them) and the process's
 * base: peak RSS 218 MiB for homer at K = 256 and 5.66 GiB for the helical gear (hires) at
 * K = 1024 (OpenCL on PoCL, version 5 files) fit 117 MiB + 230 bytes each; with room. The
 * 640 used before, from homer alone, put that gear's decode at 15.6 GiB and refused it. */
#define DECODE_BYTES_PER_CANDIDATE 320.0
#define DECODE_BASE_BYTES (128.0 * 1048576.0)
#define DECODE_COMPLETION_SLACK 1.25 /* the surface completion's extra finest candidates */

double sv_codec_decode_memory(const sv_sirz *h)
{
    /* each level's candidates are 8 per voxel kept one level coarser */
    double cand = 8.0 * (double)h->nlatent, peak = cand;
    for (int s = h->stages - 1; s >= 1; s--) {
        cand = 8.0 * (double)h->counts[s] * (s == 1 ? DECODE_COMPLETION_SLACK : 1.0);
        if (cand > peak) peak = cand;
    }
    return DECODE_BASE_BYTES + DECODE_BYTES_PER_CANDIDATE * (peak + 8.0 * (double)h->nlatent);
}

size_t sv_codec_default_max_memory(void)
{
    long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
    if (pages <= 0 || page <= 0) return (size_t)4 << 30;
    return (size_t)((double)pages * (double)page / 2.0);
}

int sv_codec_decode(const uint8_t *buf, size_t n, const char *what, const sv_snc_model *m,
                    const sv_nn_backend *be, size_t max_memory, sv_sir *out, sv_codec_stats *st,
                    sv_sparse *kept_levels)
{
    memset(out, 0, sizeof *out);
    sv_codec_stats local;
    if (!st) st = &local;
    memset(st, 0, sizeof *st);
    sv_sirz h;
    sv_sparse y = {0}, t = {0};
    size_t counts[SV_SIRZ_MAX_STAGES];
    if (sv_sirz_parse(buf, n, what, &h)) return -1;
    if (!max_memory) max_memory = sv_codec_default_max_memory();
    double need = sv_codec_decode_memory(&h);
    if (need > (double)max_memory)
        return sv_fail("%s: decoding needs about %.0f MiB (%llu latents, %llu voxels at stride 2, %llu at stride 1), "
                       "more than the %.0f MiB allowed (--max-memory)",
                       what, need / 1048576.0, (unsigned long long)h.nlatent,
                       (unsigned long long)(h.stages > 1 ? h.counts[1] : 0), (unsigned long long)h.counts[0],
                       (double)max_memory / 1048576.0);
    if (sv_codec_decode_latents(buf, n, what, m, &h, &y, counts, st)) return -1;
    double t0 = sv_now();
    int rc = sv_snc_decode(be, m, &y, counts, h.flags, &t, kept_levels);
    sv_sparse_free(&y);
    if (rc) return -1;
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
