/* test_latent: the factorized entropy model's export to integer CDF tables
 * (src/model/entropy_model.c) and the latent feature coder (src/codec/latent_coder.c).
 * - the likelihoods of a channel sum to 1 and the tables follow them (cross entropy of
 *   the tables within 0.5% of the model's entropy);
 * - the exported model passes the .snc validator after a save/load round trip;
 * - random latents drawn from the tables, plus escapes up to +-SV_LATENT_MAX, decode
 *   exactly; the stream is within 0.5% (+ 8 bytes) of the ideal code length;
 * - every truncation of a stream and a sweep of flipped bytes never crash, and
 *   truncations are rejected; out-of-range values are refused by the encoder. */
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
    CHECK(sv_latent_encode(&m, one, 1, &buf, &len) != 0, "coding without tables accepted");
    CHECK(sv_entropy_export(&m) == 0, "%s", sv_last_error());
    printf("tables: %d symbols from %d, %.2f bits per latent at best\n", m.ncdf, m.cdf_min,
           sv_latent_min_bits(&m));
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

    /* round trip of random latents */
    size_t n = 20000;
    int32_t *sym = malloc(n * 16 * sizeof *sym), *dec = malloc(n * 16 * sizeof *dec);
    double ideal = 0.0;
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < 16; c++) {
            sym[i * 16 + c] = draw(&m, c);
            ideal += sv_entropy_table_bits(&m, c, sym[i * 16 + c]);
        }
    sym[0] = SV_LATENT_MAX, sym[1] = -SV_LATENT_MAX, sym[2] = m.cdf_min - 1, sym[3] = m.cdf_min + m.ncdf;
    CHECK(sv_latent_encode(&m, sym, n, &buf, &len) == 0, "%s", sv_last_error());
    CHECK(sv_latent_decode(&m, buf, len, n, dec) == 0, "%s", sv_last_error());
    CHECK(!memcmp(sym, dec, n * 16 * sizeof *sym), "latents decode exactly");
    printf("%zu latents: %zu bytes, ideal %.0f bytes (%.3f%% over), %.2f bits per latent\n", n, len,
           ideal / 8.0, 100.0 * (8.0 * (double)len / ideal - 1.0), 8.0 * (double)len / (double)n);
    CHECK((double)len <= ideal / 8.0 * 1.005 + 8.0, "stream %zu bytes, ideal %.0f", len, ideal / 8.0);

    /* hostile streams: every truncation of a short stream fails, flips never crash */
    uint8_t *small = NULL;
    size_t slen = 0;
    CHECK(sv_latent_encode(&m, sym, 200, &small, &slen) == 0, "%s", sv_last_error());
    int truncs = 1;
    for (size_t cut = 0; cut + 8 < slen; cut++) truncs &= sv_latent_decode(&m, small, cut, 200, dec) != 0;
    CHECK(truncs, "every truncation (more than 8 bytes short) rejected");
    uint8_t *x = malloc(slen);
    int decoded = 0;
    for (int t = 0; t < 2000; t++) {
        memcpy(x, small, slen);
        x[next() % slen] ^= (uint8_t)(1 + next() % 255);
        decoded += sv_latent_decode(&m, x, slen, 200, dec) == 0;
    }
    printf("flipped bytes: %d of 2000 streams still decode (to other values)\n", decoded);
    sym[5] = SV_LATENT_MAX + 1;
    uint8_t *bad = NULL;
    size_t blen;
    CHECK(sv_latent_encode(&m, sym, 1, &bad, &blen) != 0, "out-of-range value accepted");
    free(x), free(small), free(buf), free(bad), free(sym), free(dec);
    sv_snc_model_free(&m);
    return check_result("test_latent");
}
