/* test_latent: the factorized entropy model's export to integer CDF tables
 * (src/model/entropy_model.c) and the latent feature coder (src/codec/latent_coder.c).
 * - the likelihoods of a channel sum to 1 and the tables follow them (cross entropy of
 *   the tables within 0.5% of the model's entropy);
 * - the exported model passes the .snc validator after a save/load round trip;
 * - both codings (static tables, context-adaptive): random latents drawn from the tables,
 *   plus escapes up to +-SV_LATENT_MAX, decode exactly; the stream is within 0.5% (static)
 *   or 15% (adaptive, fast-moving models) of the tables' ideal code length; a spatially smooth field decodes
 *   exactly and the context coding spends at least 20% fewer bytes on it; a flat block
 *   (latents constant along z: copies) costs it under a tenth of the static coding;
 * - every truncation of a stream and a sweep of flipped bytes never crash, and
 *   truncations are rejected; out-of-range values are refused by the encoder; no stream
 *   beats sv_latent_min_bits (the decoder's allocation bound);
 * - the context coding's measurer (sv_latent_costs): its bits are the stream's within a
 *   few bytes, and the marginal cost of the last symbol one up or down is what measuring
 *   the changed latents says (exactly for a coded voxel, within the flags it leaves out
 *   for a copied one, which must cost at least a voxel coded in full);
 * - inter-frame coding (a reference frame, sv_latent_encode_ref): without one it is the
 *   context coding byte for byte; a frame that mostly repeats its reference decodes
 *   exactly, costs under half of it coded alone, is measured within a few bytes; a frame
 *   equal to its reference stays above the allocation bound; truncations are rejected,
 *   flips never crash, and another reference does not decode the frame. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "entropy_model.h"
#include "error.h"
#include "latent_coder.h"
#include "snc_model.h"

static unsigned long long rng = 0x2545F4914F6CDD1Dull;
static uint32_t next(void)
{
    rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
    return (uint32_t)(rng >> 32);
}

/* A symbol of channel c drawn from its table (escape mass: a value far outside). */
/* sv_latent_costs' total for sym, and its marginals of element at (up, down). */
static double measured(const sv_snc_model *m, const int32_t *co, const int32_t *sym, size_t n, size_t at, float *up,
                       float *down)
{
    double bits = -1.0;
    float *u = malloc(n * 16 * sizeof *u), *d = malloc(n * 16 * sizeof *d);
    CHECK(u && d && sv_latent_costs(m, co, sym, n, &bits, u, d) == 0, "%s", sv_last_error());
    if (up) *up = u[at], *down = d[at];
    free(u), free(d);
    return bits;
}

/* Checks the measurer's marginals of sym's last element against measuring the change. */
static void check_marginals(const sv_snc_model *m, const int32_t *co, int32_t *sym, size_t n, const char *what,
                            double tol)
{
    size_t at = n * 16 - 1;
    float up, down;
    double base = measured(m, co, sym, n, at, &up, &down);
    sym[at]++;
    double plus = measured(m, co, sym, n, at, NULL, NULL) - base;
    sym[at] -= 2;
    double minus = measured(m, co, sym, n, at, NULL, NULL) - base;
    sym[at]++;
    printf("%s: last symbol one up %+.3f bits (measured %+.3f), one down %+.3f (%+.3f)\n", what, up, plus, down, minus);
    CHECK(fabs(up - plus) <= tol && fabs(down - minus) <= tol, "%s: marginals %g %g against %g %g", what, up, down,
          plus, minus);
}

static int32_t draw(const sv_snc_model *m, int c)
{
    const uint16_t *t = m->cdf + (size_t)c * (size_t)(m->ncdf + 1);
    uint32_t u = next() & 0xFFFF;
    if (u >= t[m->ncdf]) return (next() & 1) ? SV_LATENT_MAX : -(int32_t)(next() % 5000) - m->ncdf;
    int k = 0;
    while (t[k + 1] <= u) k++;
    return m->cdf_min + k;
}

int main(void)
{
    sv_snc_arch arch = sv_snc_default_arch();
    sv_snc_model m;
    CHECK(sv_snc_model_init(&m, &arch, 5) == 0, "%s", sv_last_error());
    if (check_failures) return check_result("test_latent");
    uint8_t *buf = NULL;
    size_t len = 0;
    int32_t one[16] = {0};
    int32_t origin[3] = {0, 0, 0};
    CHECK(sv_latent_encode(&m, SV_LATENT_CONTEXT, origin, one, 1, &buf, &len) != 0, "coding without tables accepted");
    CHECK(sv_entropy_export(&m) == 0, "%s", sv_last_error());
    printf("tables: %d symbols from %d, %.2f bits per latent at best\n", m.ncdf, m.cdf_min,
           sv_latent_min_bits(&m, SV_LATENT_STATIC));
    CHECK(m.ncdf > 8 && m.ncdf <= SV_CDF_MAX_SYMBOLS, "ncdf %d", m.ncdf);

    /* the model's distribution and the tables' */
    double worst_sum = 0.0, worst_loss = 0.0;
    for (int c = 0; c < arch.width; c++) {
        const float *p = m.entropy + (size_t)c * SV_ENTROPY_PARAMS;
        const uint16_t *t = m.cdf + (size_t)c * (size_t)(m.ncdf + 1);
        double sum = 0.0, h = 0.0, x = 0.0;
        int mono = 1;
        for (int s = -20000; s <= 20000; s++) {
            double q = sv_entropy_likelihood(p, s);
            if (q > 2 * SV_LIKELIHOOD_BOUND) sum += q;
            if (q > 1e-7) {
                h -= q * log2(q);
                x += q * sv_entropy_table_bits(&m, c, s);
            }
        }
        for (int k = 0; k < m.ncdf; k++) mono &= t[k] <= t[k + 1];
        CHECK(mono && t[0] == 0 && t[m.ncdf] <= 65535, "channel %d: table not a CDF", c);
        worst_sum = fmax(worst_sum, fabs(sum - 1.0));
        worst_loss = fmax(worst_loss, x / h - 1.0);
    }
    printf("likelihoods sum to 1 within %.2g; tables cost at most %.3f%% over the entropy\n", worst_sum,
           100.0 * worst_loss);
    CHECK(worst_sum < 1e-6, "likelihoods sum to 1 within %g", worst_sum);
    CHECK(worst_loss < 0.005, "tables cost %.3f%% more than the model's entropy", 100.0 * worst_loss);

    /* the exported model is a valid .snc */
    const char *path = "test_latent.snc";
    sv_snc_model back;
    CHECK(sv_snc_model_save(&m, path) == 0 && sv_snc_model_load(path, &back) == 0, "%s", sv_last_error());
    if (!check_failures) {
        CHECK(back.ncdf == m.ncdf && back.cdf_min == m.cdf_min &&
                  !memcmp(back.cdf, m.cdf, (size_t)arch.width * (size_t)(m.ncdf + 1) * 2),
              "tables survive save/load");
        sv_snc_model_free(&back);
    }
    remove(path);

    /* random latents drawn from the tables on a random canonical set of latent cells */
    size_t n = 0, cap = 20000;
    int32_t *co = malloc(cap * 3 * sizeof *co);
    for (int32_t xx = 0; xx < 40 && n < cap; xx++)
        for (int32_t yy = 0; yy < 40 && n < cap; yy++)
            for (int32_t zz = 0; zz < 40 && n < cap; zz++)
                if (next() % 3) co[3 * n] = xx, co[3 * n + 1] = yy, co[3 * n + 2] = zz, n++;
    int32_t *sym = malloc(n * 16 * sizeof *sym), *dec = malloc(n * 16 * sizeof *dec);
    int32_t *smooth = malloc(n * 16 * sizeof *smooth);
    double ideal = 0.0;
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < 16; c++) {
            sym[i * 16 + c] = draw(&m, c);
            ideal += sv_entropy_table_bits(&m, c, sym[i * 16 + c]);
            /* a field that varies slowly in space, as a surface's latents do */
            const int32_t *q = co + 3 * i;
            smooth[i * 16 + c] = (int32_t)lrint(6.0 * sin(0.15 * q[0] + c) * cos(0.11 * q[1] - 0.3 * c) +
                                                2.0 * sin(0.07 * q[2]));
        }
    sym[0] = SV_LATENT_MAX, sym[1] = -SV_LATENT_MAX, sym[2] = m.cdf_min - 1, sym[3] = m.cdf_min + m.ncdf;
    size_t smooth_len[2] = {0, 0};
    for (int how = SV_LATENT_STATIC; how <= SV_LATENT_CONTEXT; how++) {
        const char *name = how == SV_LATENT_STATIC ? "static" : "context";
        CHECK(sv_latent_encode(&m, how, co, sym, n, &buf, &len) == 0, "%s", sv_last_error());
        CHECK(sv_latent_decode(&m, how, co, buf, len, n, dec) == 0, "%s", sv_last_error());
        CHECK(!memcmp(sym, dec, n * 16 * sizeof *sym), "%s: latents decode exactly", name);
        printf("%s: %zu latents drawn from the tables: %zu bytes, ideal %.0f bytes (%.3f%% over), %.2f bits per latent\n",
               name, n, len, ideal / 8.0, 100.0 * (8.0 * (double)len / ideal - 1.0), 8.0 * (double)len / (double)n);
        /* the static tables are the ideal code for these i.i.d. draws; the adaptive models,
         * tuned to move fast for real latents (long runs), pay about 13% on them */
        double slack = how == SV_LATENT_STATIC ? 1.005 : 1.15;
        CHECK((double)len <= ideal / 8.0 * slack + 8.0, "%s: stream %zu bytes, ideal %.0f", name, len, ideal / 8.0);
        free(buf), buf = NULL;
        CHECK(sv_latent_encode(&m, how, co, smooth, n, &buf, &smooth_len[how]) == 0 &&
                  sv_latent_decode(&m, how, co, buf, smooth_len[how], n, dec) == 0 &&
                  !memcmp(smooth, dec, n * 16 * sizeof *dec),
              "%s: a smooth field round-trips", name);
        free(buf), buf = NULL;

        /* hostile streams: every truncation of a short stream fails, flips never crash */
        uint8_t *small = NULL;
        size_t slen = 0;
        CHECK(sv_latent_encode(&m, how, co, sym, 200, &small, &slen) == 0, "%s", sv_last_error());
        int truncs = 1;
        for (size_t cut = 0; cut + 8 < slen; cut++) truncs &= sv_latent_decode(&m, how, co, small, cut, 200, dec) != 0;
        CHECK(truncs, "%s: every truncation (more than 8 bytes short) rejected", name);
        uint8_t *x = malloc(slen);
        int decoded = 0;
        for (int t = 0; t < 2000; t++) {
            memcpy(x, small, slen);
            x[next() % slen] ^= (uint8_t)(1 + next() % 255);
            decoded += sv_latent_decode(&m, how, co, x, slen, 200, dec) == 0;
        }
        printf("%s: flipped bytes: %d of 2000 streams still decode (to other values)\n", name, decoded);
        int32_t keep = sym[5];
        sym[5] = SV_LATENT_MAX + 1;
        uint8_t *bad = NULL;
        size_t blen;
        CHECK(sv_latent_encode(&m, how, co, sym, 1, &bad, &blen) != 0, "%s: out-of-range value accepted", name);
        sym[5] = keep;
        /* no stream is cheaper per voxel than the bound the decoder's allocation check uses */
        CHECK(8.0 * (double)smooth_len[how] >= (double)n * sv_latent_min_bits(&m, how) - 64.0,
              "%s: %zu bytes for %zu voxels beat the %.4f-bit bound", name, smooth_len[how], n,
              sv_latent_min_bits(&m, how));
        free(x), free(small), free(bad);
    }
    /* a flat part: a dense block whose latents do not change along z, so every voxel above
     * the first layer is a copy of its Z neighbour, which must cost next to nothing */
    {
        size_t nf = 0;
        for (int32_t xx = 0; xx < 20; xx++)
            for (int32_t yy = 0; yy < 20; yy++)
                for (int32_t zz = 0; zz < 20; zz++, nf++) {
                    co[3 * nf] = xx, co[3 * nf + 1] = yy, co[3 * nf + 2] = zz;
                    for (int c = 0; c < 16; c++) smooth[nf * 16 + c] = (int32_t)((xx * 7 + yy * 3 + c) % 9) - 4;
                }
        size_t flat[2];
        for (int how = SV_LATENT_STATIC; how <= SV_LATENT_CONTEXT; how++) {
            CHECK(sv_latent_encode(&m, how, co, smooth, nf, &buf, &flat[how]) == 0 &&
                      sv_latent_decode(&m, how, co, buf, flat[how], nf, dec) == 0 &&
                      !memcmp(smooth, dec, nf * 16 * sizeof *dec),
                  "a flat block round-trips");
            free(buf), buf = NULL;
        }
        printf("flat block: static %zu bytes, context %zu bytes (%.3f bits per voxel)\n", flat[0], flat[1],
               8.0 * (double)flat[1] / (double)nf);
        CHECK((double)flat[1] < 0.1 * (double)flat[0], "copies of the Z neighbour are not cheap");
        /* its last voxel is a copy: moving it costs the whole voxel (the later flags aside) */
        check_marginals(&m, co, smooth, nf, "flat block", 3.0);
        float up, down;
        measured(&m, co, smooth, nf, nf * 16 - 1, &up, &down);
        CHECK(up > 16.0 && down > 16.0, "breaking a copy costs %g / %g bits, less than a voxel", up, down);
    }
    /* the measurer against the coder, on the drawn latents (no copies among them) */
    {
        CHECK(sv_latent_encode(&m, SV_LATENT_CONTEXT, co, sym, n, &buf, &len) == 0, "%s", sv_last_error());
        double bits = measured(&m, co, sym, n, 0, NULL, NULL);
        printf("measured: %.1f bits, stream %zu bytes\n", bits, len);
        CHECK(fabs(8.0 * (double)len - bits) <= 64.0 + 0.002 * bits, "measured %.0f bits, coded %zu bytes", bits, len);
        free(buf), buf = NULL;
        sym[n * 16 - 1] = 1; /* within the unary flags, where a step changes the cost */
        check_marginals(&m, co, sym, n, "drawn latents", 1e-3);
        float up, down;
        measured(&m, co, sym, n, n * 16 - 1, &up, &down);
        CHECK(up != 0.0f && down != 0.0f, "the marginals of a coded symbol are 0");
    }
    /* inter-frame: frame b on a cell set that loses and gains a few of frame a's, 70% of its
     * voxels repeating a's, the rest with one to three channels moved by one */
    {
        size_t na = 0, nb = 0, cap2 = 30 * 30 * 30;
        int32_t *ca = malloc(cap2 * 3 * sizeof *ca), *cb = malloc(cap2 * 3 * sizeof *cb);
        int32_t *sa = malloc(cap2 * 16 * sizeof *sa), *sb = malloc(cap2 * 16 * sizeof *sb);
        int32_t *db = malloc(cap2 * 16 * sizeof *db);
        for (int32_t xx = 0; xx < 30; xx++)
            for (int32_t yy = 0; yy < 30; yy++)
                for (int32_t zz = 0; zz < 30; zz++) {
                    uint32_t r = next() % 100;
                    int in_a = r < 50, in_b = (r < 45) || (r >= 50 && r < 53);
                    int32_t v[16];
                    for (int c = 0; c < 16; c++) v[c] = (int32_t)lrint(5.0 * sin(0.2 * xx + c) * cos(0.13 * yy - c)) + (int32_t)(next() % 3) - 1;
                    if (in_a) {
                        memcpy(ca + 3 * na, (int32_t[3]){xx, yy, zz}, 3 * sizeof *ca);
                        memcpy(sa + 16 * na, v, sizeof v), na++;
                    }
                    if (in_b) {
                        if (next() % 10 >= 7)
                            for (int k = 1 + (int)(next() % 3); k > 0; k--) v[next() % 16] += next() % 2 ? 1 : -1;
                        memcpy(cb + 3 * nb, (int32_t[3]){xx, yy, zz}, 3 * sizeof *cb);
                        memcpy(sb + 16 * nb, v, sizeof v), nb++;
                    }
                }
        sv_latent_frame ra = {ca, sa, na, 0};
        uint8_t *alone = NULL, *same = NULL, *pred = NULL;
        size_t nalone = 0, nsame = 0, npred = 0;
        CHECK(sv_latent_encode(&m, SV_LATENT_CONTEXT, cb, sb, nb, &alone, &nalone) == 0 &&
                  sv_latent_encode_ref(&m, NULL, cb, sb, nb, &same, &nsame) == 0 &&
                  sv_latent_encode_ref(&m, &ra, cb, sb, nb, &pred, &npred) == 0,
              "%s", sv_last_error());
        CHECK(nsame == nalone && !memcmp(same, alone, nalone), "without a reference: not the context coding");
        CHECK(sv_latent_decode_ref(&m, &ra, cb, pred, npred, nb, db) == 0 && !memcmp(db, sb, nb * 16 * sizeof *db),
              "a predicted frame decodes exactly: %s", sv_last_error());
        printf("inter-frame: %zu latents (%zu in the reference), alone %zu bytes, predicted %zu (%+.1f%%)\n", nb, na,
               nalone, npred, 100.0 * ((double)npred / (double)nalone - 1.0));
        CHECK(2 * npred < nalone, "predicted %zu bytes, alone %zu", npred, nalone);
        double bits = 0;
        CHECK(sv_latent_bits_ref(&m, &ra, cb, sb, nb, &bits) == 0 && fabs(8.0 * (double)npred - bits) <= 64.0 + 0.002 * bits,
              "measured %.0f bits, coded %zu bytes", bits, npred);
        int rej = sv_latent_decode_ref(&m, &ra, cb, pred, npred, nb, db) == 0 &&
                  (sv_latent_decode_ref(&m, NULL, cb, pred, npred, nb, db) != 0 || memcmp(db, sb, nb * 16 * sizeof *db));
        CHECK(rej, "decoded without its reference, the frame comes back as it was");
        /* .sirs version 3's coding (blind to the reference value where a symbol differs)
         * still decodes; the difference coding is the smaller where symbols move by one */
        sv_latent_frame r3 = {ca, sa, na, 1};
        uint8_t *pred3 = NULL;
        size_t npred3 = 0;
        CHECK(sv_latent_encode_ref(&m, &r3, cb, sb, nb, &pred3, &npred3) == 0 &&
                  sv_latent_decode_ref(&m, &r3, cb, pred3, npred3, nb, db) == 0 && !memcmp(db, sb, nb * 16 * sizeof *db),
              "version 3's inter-frame coding decodes exactly: %s", sv_last_error());
        printf("inter-frame: as version 3 codes it %zu bytes, by differences %zu (%+.1f%%)\n", npred3, npred,
               100.0 * ((double)npred / (double)npred3 - 1.0));
        CHECK(npred < npred3, "the difference coding %zu bytes, version 3's %zu", npred, npred3);
        CHECK(sv_latent_decode_ref(&m, &r3, cb, pred, npred, nb, db) != 0 || memcmp(db, sb, nb * 16 * sizeof *db),
              "a version 4 stream decoded as version 3 comes back as it was");
        free(pred3);
        /* hostile: truncations rejected, flips never crash */
        int truncs = 1;
        for (size_t cut = 0; cut + 8 < npred; cut += 1 + npred / 300)
            truncs &= sv_latent_decode_ref(&m, &ra, cb, pred, cut, nb, db) != 0;
        CHECK(truncs, "inter-frame: a truncation (more than 8 bytes short) decoded");
        uint8_t *x = malloc(npred);
        for (int t = 0; t < 300; t++) {
            memcpy(x, pred, npred);
            x[next() % npred] ^= (uint8_t)(1 + next() % 255);
            sv_latent_decode_ref(&m, &ra, cb, x, npred, nb, db);
        }
        free(x);
        /* a frame equal to its reference: the cheapest it gets, still above the bound */
        uint8_t *eq = NULL;
        size_t neq = 0;
        CHECK(sv_latent_encode_ref(&m, &ra, ca, sa, na, &eq, &neq) == 0, "%s", sv_last_error());
        double bound = sv_latent_min_bits(&m, SV_LATENT_CONTEXT);
        printf("inter-frame: a frame equal to its reference, %zu latents: %zu bytes (bound %.0f)\n", na, neq,
               (double)na * bound / 8.0);
        CHECK(8.0 * (double)neq >= (double)na * bound - 64.0, "%zu bytes for %zu repeated voxels beat the bound", neq, na);
        /* a caller's reference out of the coded range is refused, not stepped from */
        int32_t saved = sa[0];
        sa[0] = SV_LATENT_MAX + 1;
        uint8_t *bad = NULL;
        size_t nbad = 0;
        CHECK(sv_latent_encode_ref(&m, &ra, cb, sb, nb, &bad, &nbad) != 0 &&
                  sv_latent_decode_ref(&m, &ra, cb, pred, npred, nb, db) != 0,
              "a reference value beyond SV_LATENT_MAX was accepted");
        sa[0] = saved, free(bad);
        free(eq), free(alone), free(same), free(pred);
        free(ca), free(cb), free(sa), free(sb), free(db);
    }
    printf("smooth field: static %zu bytes, context %zu bytes (%+.1f%%)\n", smooth_len[0], smooth_len[1],
           100.0 * ((double)smooth_len[1] / (double)smooth_len[0] - 1.0));
    CHECK((double)smooth_len[1] < 0.8 * (double)smooth_len[0], "the context coding does not use the spatial correlation");
    free(sym), free(dec), free(smooth), free(co);
    sv_snc_model_free(&m);
    return check_result("test_latent");
}
