/* The SNC model: initialisation, the .snc file round trip, and a parser that rejects
 * every malformed file with one clean error (src/model/FORMAT_snc.md). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "checksum.h"
#include "embedded.h"
#include "error.h"
#include "models.h"
#include "snc_model.h"

/* defined in src/model/snc_model.c */

static uint64_t rs = 12345;
static uint64_t rnd(void)
{
    rs ^= rs << 13;
    rs ^= rs >> 7;
    rs ^= rs << 17;
    return rs;
}

static void hex(const uint8_t *d, char *out)
{
    for (int k = 0; k < 32; k++) snprintf(out + 2 * k, 3, "%02x", d[k]);
}

static uint8_t *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *b = malloc((size_t)len + 1);
    *n = fread(b, 1, (size_t)len, f);
    fclose(f);
    return b;
}

static size_t params(const sv_snc_model *m)
{
    size_t n = (size_t)m->arch.width * SV_ENTROPY_PARAMS;
    for (size_t i = 0; i < m->nlayers; i++)
        n += sv_layer_weights(&m->layers[i].desc) + (size_t)m->layers[i].desc.cout;
    return n;
}

static void put32(uint8_t *p, uint32_t v)
{
    for (int k = 0; k < 4; k++) p[k] = (uint8_t)(v >> (8 * k));
}
static void fix_crc(uint8_t *b, size_t n) { put32(b + n - 4, sv_crc32(b, n - 4)); }

/* 1 if parsing b fails cleanly (an error recorded, m left zeroed). */
static int rejects(const uint8_t *b, size_t n)
{
    sv_snc_model m;
    uint8_t *copy = malloc(n ? n : 1); /* exact-size copy so ASan catches over-reads */
    if (n) memcpy(copy, b, n);
    int rc = sv_snc_model_parse(copy, n, "t.snc", &m);
    free(copy);
    if (rc == 0) {
        sv_snc_model_free(&m);
        return 0;
    }
    return m.layers == NULL && m.entropy == NULL && sv_last_error()[0] != 0;
}

static int same_model(const sv_snc_model *a, const sv_snc_model *b)
{
    if (memcmp(&a->arch, &b->arch, sizeof a->arch) || a->nlayers != b->nlayers || a->ncdf != b->ncdf ||
        a->cdf_min != b->cdf_min || memcmp(a->id, b->id, 32))
        return 0;
    for (size_t i = 0; i < a->nlayers; i++) {
        const sv_snc_layer *x = &a->layers[i], *y = &b->layers[i];
        size_t nw = sv_layer_weights(&x->desc);
        if (x->desc.kind != y->desc.kind || x->desc.cin != y->desc.cin || x->desc.cout != y->desc.cout ||
            memcmp(&x->scale, &y->scale, 4) || memcmp(x->q, y->q, nw) || memcmp(x->w, y->w, nw * 4) ||
            memcmp(x->b, y->b, (size_t)x->desc.cout * 4))
            return 0;
    }
    if (memcmp(a->entropy, b->entropy, (size_t)a->arch.width * SV_ENTROPY_PARAMS * 4)) return 0;
    if (a->ncdf && memcmp(a->cdf, b->cdf, (size_t)a->arch.width * ((size_t)a->ncdf + 1) * 2)) return 0;
    return 1;
}

int main(void)
{
    /* hashes against their standard test vectors */
    uint8_t d[32];
    char h[65];
    sv_sha256((const uint8_t *)"", 0, d);
    hex(d, h);
    CHECK(strcmp(h, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855") == 0, "%s", h);
    sv_sha256((const uint8_t *)"abc", 3, d);
    hex(d, h);
    CHECK(strcmp(h, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad") == 0, "%s", h);
    const char *two = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
    sv_sha256((const uint8_t *)two, strlen(two), d);
    hex(d, h);
    CHECK(strcmp(h, "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1") == 0, "%s", h);
    CHECK(sv_crc32((const uint8_t *)"123456789", 9) == 0xCBF43926u, "crc %08x",
          sv_crc32((const uint8_t *)"123456789", 9));

    /* init: parameter count, exact quantisation, entropy init */
    sv_snc_arch arch = sv_snc_default_arch();
    sv_snc_model a, b, c;
    CHECK(sv_snc_model_init(&a, &arch, 1) == 0, "%s", sv_last_error());
    CHECK(params(&a) == 431779, "%zu parameters", params(&a));
    int exact = 1;
    for (size_t i = 0; i < a.nlayers; i++) {
        const sv_snc_layer *l = &a.layers[i];
        size_t nw = sv_layer_weights(&l->desc);
        int mx = 0;
        for (size_t k = 0; k < nw; k++) {
            if (l->w[k] != (float)l->q[k] * l->scale || l->q[k] < -127) exact = 0;
            if (abs(l->q[k]) > mx) mx = abs(l->q[k]);
        }
        if (mx != 127) exact = 0; /* the largest weight maps to +-127 */
        for (int k = 0; k < l->desc.cout; k++)
            if (l->b[k] != 0.0f) exact = 0;
    }
    CHECK(exact, "weights are q * scale with max |q| = 127 and zero biases");
    /* He-normal: the first SConv3 has std sqrt(2 / 432) */
    for (size_t i = 0; i < a.nlayers; i++)
        if (a.layers[i].desc.kind == SV_LAYER_SCONV3) {
            size_t nw = sv_layer_weights(&a.layers[i].desc);
            double s2 = 0;
            for (size_t k = 0; k < nw; k++) s2 += (double)a.layers[i].w[k] * a.layers[i].w[k];
            double sd = sqrt(s2 / (double)nw), want = sqrt(2.0 / 432.0);
            CHECK(fabs(sd - want) < 0.05 * want, "sconv std %g, want %g", sd, want);
            break;
        }
    float m3 = (float)log(expm1(1.0 / pow(8.0, 0.25) / 3.0)), m1 = (float)log(expm1(1.0 / pow(8.0, 0.25)));
    CHECK(a.entropy[0] == m3 && a.entropy[20] == m3 && a.entropy[21] == m1 && a.entropy[23] == m1,
          "matrix init %g %g %g", (double)a.entropy[0], (double)a.entropy[20], (double)a.entropy[23]);
    int eok = 1;
    for (int ch = 0; ch < arch.width; ch++) {
        const float *e = a.entropy + ch * SV_ENTROPY_PARAMS;
        for (int k = 24; k < 34; k++)
            if (!(e[k] >= -0.5f && e[k] <= 0.5f)) eok = 0;
        for (int k = 34; k < 43; k++)
            if (e[k] != 0.0f) eok = 0;
    }
    CHECK(eok, "entropy biases in [-0.5, 0.5], factors 0");

    /* round trip, bit exact; id = SHA-256 of the file */
    const char *p1 = "test_model_a.snc", *p2 = "test_model_b.snc";
    uint8_t init_id[32];
    memcpy(init_id, a.id, 32);
    CHECK(sv_snc_model_save(&a, p1) == 0, "%s", sv_last_error());
    CHECK(memcmp(init_id, a.id, 32) == 0, "init's id is the saved file's id");
    CHECK(sv_snc_model_load(p1, &b) == 0, "%s", sv_last_error());
    CHECK(same_model(&a, &b), "round trip is bit exact");
    size_t n1 = 0, n2 = 0;
    uint8_t *f1 = slurp(p1, &n1);
    CHECK(f1 != NULL, "read back");
    sv_sha256(f1, n1, d);
    CHECK(memcmp(d, b.id, 32) == 0, "id is the SHA-256 of the file");
    sv_snc_model_free(&b);

    /* same seed same bytes, other seed other bytes */
    CHECK(sv_snc_model_init(&b, &arch, 1) == 0 && sv_snc_model_save(&b, p2) == 0, "%s", sv_last_error());
    uint8_t *f2 = slurp(p2, &n2);
    CHECK(f2 && n1 == n2 && memcmp(f1, f2, n1) == 0, "same seed, same file");
    free(f2);
    sv_snc_model_free(&b);
    CHECK(sv_snc_model_init(&c, &arch, 2) == 0 && sv_snc_model_save(&c, p2) == 0, "%s", sv_last_error());
    f2 = slurp(p2, &n2);
    CHECK(f2 && n1 == n2 && memcmp(f1, f2, n1) != 0 && memcmp(a.id, c.id, 32) != 0, "seeds differ");
    free(f2);
    sv_snc_model_free(&c);

    /* CDF tables round trip */
    a.ncdf = 5;
    a.cdf_min = -2;
    a.cdf = malloc((size_t)arch.width * 6 * sizeof *a.cdf);
    for (int ch = 0; ch < arch.width; ch++)
        for (int k = 0; k < 6; k++) a.cdf[ch * 6 + k] = (uint16_t)(k * 10000 + (k ? ch : 0));
    CHECK(sv_snc_model_save(&a, p2) == 0, "%s", sv_last_error());
    CHECK(sv_snc_model_load(p2, &b) == 0, "%s", sv_last_error());
    CHECK(same_model(&a, &b), "round trip with CDF tables");
    sv_snc_model_free(&b);
    size_t nc = 0;
    uint8_t *fc = slurp(p2, &nc);
    fc[nc - 4 - 2 * 6 + 4] = 0; /* entry 2 of the last channel's table = 0: now decreasing */
    fc[nc - 4 - 2 * 6 + 5] = 0;
    fix_crc(fc, nc);
    CHECK(rejects(fc, nc) && strstr(sv_last_error(), "decreases"), "decreasing CDF: %s", sv_last_error());
    free(fc);
    remove(p2);

    /* rejections */
    int all = 1;
    for (size_t k = 0; k < 64; k++)
        if (!rejects(f1, k)) all = 0, printf("accepted truncation at %zu\n", k);
    for (int t = 0; t < 50; t++) {
        size_t k = (size_t)(rnd() % n1);
        if (!rejects(f1, k)) all = 0, printf("accepted truncation at %zu\n", k);
    }
    CHECK(all, "every truncation rejected");
    uint8_t *x = malloc(n1 + 1);
    memcpy(x, f1, n1);
    x[n1] = 0;
    CHECK(rejects(x, n1 + 1) && strstr(sv_last_error(), "trailing"), "trailing byte: %s", sv_last_error());
    memcpy(x, f1, n1);
    x[3] = '2';
    CHECK(rejects(x, n1) && strstr(sv_last_error(), "magic"), "magic: %s", sv_last_error());
    memcpy(x, f1, n1);
    put32(x + 4, 3);
    fix_crc(x, n1);
    CHECK(rejects(x, n1) && strstr(sv_last_error(), "version"), "version: %s", sv_last_error());
    memcpy(x, f1, n1);
    put32(x + 4, 2); /* version 2 without its rate section */
    fix_crc(x, n1);
    CHECK(rejects(x, n1) && strstr(sv_last_error(), "rate section"), "version 2, no rates: %s", sv_last_error());
    for (int delta = -1; delta <= 1; delta += 2) {
        memcpy(x, f1, n1);
        put32(x + 24, (uint32_t)((long)a.nlayers + delta));
        fix_crc(x, n1);
        CHECK(rejects(x, n1) && strstr(sv_last_error(), "layer count"), "layer count: %s", sv_last_error());
    }
    memcpy(x, f1, n1);
    put32(x + 12, 1000);
    CHECK(rejects(x, n1) && strstr(sv_last_error(), "architecture"), "width: %s", sv_last_error());
    memcpy(x, f1, n1);
    x[28] = SV_LAYER_SCONV3; /* first layer is a Lin */
    fix_crc(x, n1);
    CHECK(rejects(x, n1) && strstr(sv_last_error(), "layer 0"), "kind: %s", sv_last_error());
    memcpy(x, f1, n1);
    uint32_t nanbits = 0x7FC00000u;
    put32(x + 28 + 5, nanbits);
    fix_crc(x, n1);
    CHECK(rejects(x, n1) && strstr(sv_last_error(), "scale") && !strstr(sv_last_error(), "CRC"),
          "NaN scale fails validation: %s", sv_last_error());
    memcpy(x, f1, n1);
    x[28 + 9] = 0x80; /* weight -128 */
    fix_crc(x, n1);
    CHECK(rejects(x, n1) && strstr(sv_last_error(), "-128"), "q = -128: %s", sv_last_error());
    memcpy(x, f1, n1);
    put32(x + n1 - 4 - 2 * 16 - 8 - 4, 0x7F800000u); /* last entropy value = +inf */
    fix_crc(x, n1);
    CHECK(rejects(x, n1) && strstr(sv_last_error(), "entropy"), "inf entropy: %s", sv_last_error());
    all = 1;
    for (int t = 0; t < 100; t++) {
        memcpy(x, f1, n1);
        size_t pos = (size_t)(rnd() % n1);
        x[pos] ^= (uint8_t)(1 + rnd() % 255);
        if (!rejects(x, n1)) all = 0, printf("accepted a flipped byte at %zu\n", pos);
    }
    CHECK(all, "every flipped byte rejected");
    free(x);
    free(f1);
    remove(p1);
    CHECK(sv_snc_model_load("no/such/file.snc", &b) != 0 && strstr(sv_last_error(), "no/such/file.snc"),
          "missing file: %s", sv_last_error());
    sv_snc_model_free(&a);
    /* the shipped models' build-time digests (cmake/embed.cmake) are their bytes' SHA-256,
     * and a shipped model opened by name carries it as its id */
    int nship = 0;
    for (const sv_embedded *e = sv_models_embedded; e->name; e++, nship++) {
        sv_sha256(e->data, e->size, d);
        CHECK(!memcmp(d, e->sha256, 32), "shipped model %s: build-time digest differs from its bytes' SHA-256", e->name);
        sv_snc_model s;
        CHECK(sv_model_open(e->name, &s) == 0 && !memcmp(s.id, d, 32), "shipped model %s: %s", e->name, sv_last_error());
        sv_snc_model_free(&s);
    }
    CHECK(nship >= 1, "no shipped model");
    return check_result("test_model");
}
