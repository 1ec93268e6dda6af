/* test_codec: the whole codec (src/codec/codec.c, src/codec/sirz.c) on a real mesh at K = 64 with the
 * built-in (random) model.
 * - the latents a file holds are bit-exactly the encoder's rounded latents (coordinates
 *   and features), and decoding them is the same integer result for every device;
 * - a file encoded on OpenCL decodes through the C reference decoder and the OpenCL one
 *   to the same surface (float32 accumulation-order differences only);
 * - truncation at every header byte, every flipped byte of a sweep, a wrong model and an
 *   empty input are rejected with an error; corrupt bytes behind a recomputed CRC never
 *   crash the stream decoders;
 * - a variable-rate model: the file holds round(y * gain) at its rate position, the
 *   decoder's input is that times the inverse gain, files shrink with the rate, and a
 *   rate field outside the model's rows is refused; a version-1 file (no rate field) is
 *   still read;
 * - a decompression bomb (a small valid file of dense latents whose levels expand 8x each)
 *   is refused up front, in well under a second, by the memory estimate;
 * - the closing and the island flip on small synthetic fields.
 *   test_codec EXAMPLE_MESH */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bytes.h"
#include "check.h"
#include "checksum.h"
#include "cl_device.h"
#include "codec.h"
#include "error.h"
#include "latent_coder.h"
#include "octree_coder.h"
#include <time.h>
#include "mesh_io.h"
#include "models.h"
#include "nn_backend_cl.h"
#include "sdf.h"
#include "shapes.h"

static unsigned long long rng = 0x9E3779B97F4A7C15ull;
static uint32_t next(void)
{
    rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
    return (uint32_t)(rng >> 32);
}

static int rejects(const uint8_t *b, size_t n, const sv_snc_model *m)
{
    sv_sirz h;
    sv_sparse y;
    size_t counts[SV_SIRZ_MAX_STAGES];
    if (sv_codec_decode_latents(b, n, "test", m, &h, &y, counts, NULL) == 0) {
        sv_sparse_free(&y);
        return 0;
    }
    return 1;
}

/* The closing (sv_snc_close) on a 4^3 block of a linear distance whose sign is that of
 * x - 1.5: a voxel taken out next to the surface comes back with its value (the
 * extrapolation is exact for a linear field) and the block is whole again; one whose
 * cubes all keep one sign, or two corners of one cube, stay out. */
static void check_close(void)
{
    for (int c = 0; c < 3; c++) {
        /* the voxels taken out ({-1, 0, 0}: none) */
        static const int32_t out[3][2][3] = {{{1, 2, 1}, {-1, 0, 0}}, {{0, 2, 1}, {-1, 0, 0}},
                                             {{1, 1, 1}, {2, 1, 1}}};
        sv_sparse t = {0};
        CHECK(sv_sparse_alloc(&t, 64, 1) == 0, "%s", sv_last_error());
        size_t n = 0;
        for (int32_t x = 0; x < 4; x++)
            for (int32_t y = 0; y < 4; y++)
                for (int32_t z = 0; z < 4; z++) {
                    int gone = 0;
                    for (int k = 0; k < 2; k++) gone |= out[c][k][0] == x && out[c][k][1] == y && out[c][k][2] == z;
                    if (gone) continue;
                    t.coords[3 * n] = x, t.coords[3 * n + 1] = y, t.coords[3 * n + 2] = z;
                    t.feats[n++] = (float)x - 1.5f + 0.1f * (float)y - 0.05f * (float)z;
                }
        t.n = n;
        long added = sv_snc_close(&t);
        const int32_t *p = out[c][0];
        const float want = (float)p[0] - 1.5f + 0.1f * (float)p[1] - 0.05f * (float)p[2];
        if (c == 0) {
            size_t at = (size_t)(p[0] * 16 + p[1] * 4 + p[2]);
            CHECK(added == 1 && t.n == 64 && !memcmp(t.coords + 3 * at, p, 3 * sizeof *p) &&
                      fabsf(t.feats[at] - want) < 1e-5f,
                  "closing a voxel next to the surface: %ld added, %zu voxels, value %g for %g", added, t.n,
                  t.n == 64 ? (double)t.feats[at] : 0.0, (double)want);
            int ordered = 1; /* the whole block in canonical order: voxel i at (i / 16, i / 4 % 4, i % 4) */
            for (size_t i = 0; i < t.n; i++)
                ordered &= t.coords[3 * i] * 16 + t.coords[3 * i + 1] * 4 + t.coords[3 * i + 2] == (int32_t)i;
            CHECK(ordered, "the closed block is in canonical order");
        } else {
            CHECK(added == 0 && t.n == n, "case %d: the closing added %ld corners", c, added);
        }
        sv_sparse_free(&t);
    }
}

/* The island flip (sv_snc_islands) on a 14^3 block of the distance x - 6.5 (both sides
 * larger pieces than the flip takes): a bubble of one or two negative voxels among the
 * positive ones is negated when a missing voxel next to it leaves a cube open, and stays
 * when every cube is whole; a voxel missing at the real surface flips nothing. */
static void check_islands(void)
{
    enum { B = 14 };
    static const struct { int32_t bubble[2][3], gone[3]; long want; } cs[4] = {
        {{{10, 7, 7}, {-1, 0, 0}}, {11, 7, 7}, 1},  /* a one-voxel bubble at a hole */
        {{{10, 7, 7}, {-1, 0, 0}}, {-1, 0, 0}, 0},  /* the same bubble, closed: left alone */
        {{{-1, 0, 0}, {-1, 0, 0}}, {6, 7, 7}, 0},   /* a hole in the real surface */
        {{{10, 7, 7}, {10, 8, 7}}, {11, 7, 7}, 2}}; /* a two-voxel bubble */
    for (int c = 0; c < 4; c++) {
        sv_sparse t = {0};
        CHECK(sv_sparse_alloc(&t, B * B * B, 1) == 0, "%s", sv_last_error());
        size_t n = 0;
        for (int32_t x = 0; x < B; x++)
            for (int32_t y = 0; y < B; y++)
                for (int32_t z = 0; z < B; z++) {
                    const int32_t *g = cs[c].gone;
                    if (g[0] == x && g[1] == y && g[2] == z) continue;
                    float v = (float)x - 6.5f;
                    for (int k = 0; k < 2; k++)
                        if (cs[c].bubble[k][0] == x && cs[c].bubble[k][1] == y && cs[c].bubble[k][2] == z) v = -0.3f;
                    t.coords[3 * n] = x, t.coords[3 * n + 1] = y, t.coords[3 * n + 2] = z, t.feats[n++] = v;
                }
        t.n = n;
        long flipped = sv_snc_islands(&t);
        size_t neg = 0;
        for (size_t i = 0; i < t.n; i++) neg += t.feats[i] < 0.0f;
        const size_t neg_want = 7 * B * B + (size_t)(cs[c].gone[0] == 6 ? -1 : 0) +
                                (cs[c].want ? 0 : (cs[c].bubble[0][0] >= 0) + (cs[c].bubble[1][0] >= 0));
        CHECK(flipped == cs[c].want && neg == neg_want, "island flip case %d: %ld voxels flipped (want %ld), %zu negative "
              "(want %zu)", c, flipped, cs[c].want, neg, neg_want);
        sv_sparse_free(&t);
    }
}

int main(int argc, char **argv)
{
    check_close();
    check_islands();
    sv_mesh mesh;
    int ex = test_example_mesh(argc, argv, "test_codec", &mesh);
    if (ex) return ex;
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = 64;
    sv_sir sir;
    CHECK(sv_mesh_to_sir(&mesh, &o, &sir, NULL) == 0, "%s", sv_last_error());
    sv_mesh_free(&mesh);
    sv_snc_model m, other;
    CHECK(sv_model_open(NULL, &m) == 0, "%s", sv_last_error());
    sv_cl dev;
    sv_cl_nn nn;
    CHECK(sv_cl_open(&dev, NULL) == 0 && sv_cl_nn_init(&nn, &dev) == 0, "%s", sv_last_error());
    if (check_failures) return check_result("test_codec");
    sv_nn_backend ref, cl;
    sv_nn_backend_ref(&ref);
    sv_nn_backend_cl(&cl, &nn, NULL);

    /* encode on OpenCL; the file's latents are the encoder's, rounded */
    uint8_t *file = NULL;
    size_t n = 0;
    sv_codec_stats st;
    CHECK(sv_codec_encode(&sir, &m, &cl, 0.0, &file, &n, &st) == 0, "%s", sv_last_error());
    printf("K=64: %zu voxels, %zu latents, %zu bytes (coords %zu, features %zu)\n", st.voxels, st.latents, n,
           st.coords_bytes, st.feats_bytes);
    sv_sparse in, y, yh;
    size_t counts[2], fcounts[SV_SIRZ_MAX_STAGES];
    sv_sirz h;
    CHECK(sv_codec_input(&sir, &in) == 0 && sv_snc_encode(&cl, &m, &in, &y, counts) == 0, "%s", sv_last_error());
    /* a variable-rate model codes round(y * gain) and decodes it times the inverse gain */
    float gain[SV_SNC_MAX_WIDTH], igain[SV_SNC_MAX_WIDTH];
    CHECK(sv_codec_gains(&m, 0.0, gain, igain) == 0, "%s", sv_last_error());
    for (size_t i = 0; i < y.n * (size_t)y.c; i++) y.feats[i] *= gain[i % (size_t)y.c];
    sv_snc_round(&y);
    for (size_t i = 0; i < y.n * (size_t)y.c; i++) y.feats[i] *= igain[i % (size_t)y.c];
    CHECK(sv_codec_decode_latents(file, n, "file", &m, &h, &yh, fcounts, NULL) == 0, "%s", sv_last_error());
    if (check_failures) return check_result("test_codec");
    CHECK(yh.n == y.n && !memcmp(yh.coords, y.coords, y.n * 3 * sizeof *y.coords), "latent coordinates bit-exact");
    /* as integers: round() gives -0.0 for small negatives, the file holds the integer 0 */
    int same = yh.n == y.n;
    for (size_t i = 0; same && i < y.n * 16; i++) same = yh.feats[i] == y.feats[i];
    CHECK(same, "latent features exact");
    CHECK(fcounts[0] == counts[0] && fcounts[1] == counts[1], "level counts");
    CHECK(h.res == 64 && h.band == sir.band && h.scale == sir.norm.scale, "header fields");

    /* the file's latents through both decoders: the same surface up to float32
     * accumulation order (compared before the codec clamps to the band, which would
     * hide differences) */
    sv_sparse ta = {0}, tb = {0}, kept[2] = {{0}};
    CHECK(sv_snc_decode(&ref, &m, &yh, fcounts, 0, &ta, kept) == 0, "%s", sv_last_error());
    /* the kept sets it reports: level 0 is the output's voxels, each level at least its
     * coded count (the surface completion may add) */
    CHECK(kept[0].n == ta.n && !memcmp(kept[0].coords, ta.coords, ta.n * 3 * sizeof *ta.coords),
          "level-0 kept set = the output's voxels");
    CHECK(kept[1].n >= fcounts[1], "level-1 kept set has at least the coded count (%zu of %zu)", kept[1].n, fcounts[1]);
    sv_sparse_free(&kept[0]), sv_sparse_free(&kept[1]);
    CHECK(sv_snc_decode(&cl, &m, &yh, fcounts, 0, &tb, NULL) == 0, "%s", sv_last_error());
    if (!check_failures) {
        size_t i = 0, j = 0, common = 0;
        double d = 0.0, mag = 0.0;
        while (i < ta.n && j < tb.n) {
            const int32_t *p = ta.coords + 3 * i, *q = tb.coords + 3 * j;
            int cmp = p[0] != q[0] ? (p[0] < q[0] ? -1 : 1) : p[1] != q[1] ? (p[1] < q[1] ? -1 : 1)
                      : p[2] != q[2] ? (p[2] < q[2] ? -1 : 1) : 0;
            if (cmp < 0) i++;
            else if (cmp > 0) j++;
            else {
                mag = fmax(mag, fabs((double)ta.feats[i]));
                d = fmax(d, fabs((double)ta.feats[i] - (double)tb.feats[j]));
                common++, i++, j++;
            }
        }
        printf("decoded: ref %zu voxels, opencl %zu, %zu common, max rel difference %.3g\n", ta.n, tb.n, common,
               d / mag);
        CHECK(ta.n == tb.n && common >= ta.n - ta.n / 1000, "kept sets agree (%zu of %zu)", common, ta.n);
        CHECK(d <= 1e-3 * mag, "t_hat agrees to %.3g relative", d / mag);
    }
    sv_sparse_free(&ta), sv_sparse_free(&tb);

    /* the finest stage rerun only near the stride-2 voxels the completion added gives
     * what a rerun over all of them gives, value for value (one device, the same kernels
     * on the same rows) */
    static const unsigned rerun_flags[3] = {0, SV_SNC_CLOSE | SV_SNC_SIX, SV_SNC_CLOSE | SV_SNC_FACE_RULE};
    for (int fi = 0; fi < 3; fi++) {
        const unsigned f = rerun_flags[fi];
        sv_sparse kw[2] = {{0}};
        sv_snc_rerun_mode = SV_RERUN_WHOLE;
        CHECK(sv_snc_decode(&cl, &m, &yh, fcounts, f, &ta, kw) == 0, "%s", sv_last_error());
        sv_snc_rerun_mode = SV_RERUN_PARTIAL;
        CHECK(sv_snc_decode(&cl, &m, &yh, fcounts, f, &tb, NULL) == 0, "%s", sv_last_error());
        sv_snc_rerun_mode = SV_RERUN_AUTO;
        CHECK(kw[1].n > fcounts[1], "flags %u: the completion kept stride-2 voxels (%zu > %zu): the reruns ran", f,
              kw[1].n, fcounts[1]);
        CHECK(ta.n == tb.n && !memcmp(ta.coords, tb.coords, ta.n * 3 * sizeof *ta.coords) &&
                  !memcmp(ta.feats, tb.feats, ta.n * sizeof *ta.feats),
              "flags %u: partial reruns = whole reruns (%zu and %zu voxels)", f, ta.n, tb.n);
        sv_sparse_free(&ta), sv_sparse_free(&tb), sv_sparse_free(&kw[0]), sv_sparse_free(&kw[1]);
    }
    sv_sir out;
    CHECK(sv_codec_decode(file, n, "file", &m, &cl, 0, &out, NULL, NULL) == 0 && out.n > 0 && out.res == 64,
          "%s", sv_last_error());
    if (!check_failures) sv_sir_free(&out);

    /* hostile files */
    size_t hl = h.header_len;
    CHECK(h.version == 7 && h.flags == SV_SIRZ_CLOSE && h.id_len == 8 && hl < 50,
          "a version 7 header of %zu bytes asking for the closing (version %u, flags %u)", hl, h.version, h.flags);
    memcpy(h.model_id, m.id, 32); /* whole, to pack the older versions below */
    int all = 1;
    for (size_t cut = 0; cut < hl + 8 && cut < n; cut++) all &= rejects(file, cut, &m);
    all &= rejects(file, n - 1, &m);
    CHECK(all, "every truncation rejected");
    uint8_t *x = malloc(n + 1);
    all = 1;
    for (int t = 0; t < 400; t++) {
        memcpy(x, file, n);
        size_t at = t < (int)hl ? (size_t)t : next() % n;
        x[at] ^= (uint8_t)(1 + next() % 255);
        all &= rejects(x, n, &m);
    }
    CHECK(all, "every flipped byte rejected");
    memcpy(x, file, n), x[n] = 0;
    /* the feature stream runs to the CRC: a trailing byte fails the CRC */
    CHECK(rejects(x, n + 1, &m), "trailing byte accepted");
    /* the decoder flags: the file above (the closing), the same without flags, with the
     * face rule, the 6-corner completion (and the island flip) or both too decode each as
     * sv_snc_decode with its flags, and differently (else these checks prove nothing); every
     * truncation, an unknown flag and an unknown layout bit are refused; version 4 cannot
     * carry a flag, version 5 not the island flip */
    {
        enum { NF = 6 };
        static const unsigned fl[NF] = {0, SV_SNC_CLOSE, SV_SNC_CLOSE | SV_SNC_FACE_RULE, SV_SNC_CLOSE | SV_SNC_SIX,
                                        SV_SNC_CLOSE | SV_SNC_SIX | SV_SNC_ISLANDS,
                                        SV_SNC_CLOSE | SV_SNC_FACE_RULE | SV_SNC_SIX};
        uint8_t *fv[NF] = {NULL}, *bad = NULL;
        size_t nv[NF] = {0}, nbad = 0;
        uint32_t dg[NF] = {0};
        sv_sparse tv[NF] = {{0}};
        size_t hl5 = 0;
        /* 2/3 of the counts, so that every rule has holes to work on whatever the device's
         * rounding (at the true counts this small grid may have none the closing can fill; at
         * 4/5 the closing changed nothing with step 33,456 of vr2) */
        const size_t lc[2] = {fcounts[0] * 2 / 3, fcounts[1] * 2 / 3};
        for (int k = 0; k < NF; k++) {
            sv_sirz hk = h, pk;
            hk.version = 0, hk.flags = (uint8_t)fl[k], hk.counts[0] = lc[0], hk.counts[1] = lc[1];
            sv_sparse tk = {0};
            sv_sir ok;
            sv_codec_stats sk;
            CHECK(sv_sirz_pack(&hk, &fv[k], &nv[k]) == 0 && nv[k] == nv[0] &&
                      sv_sirz_parse(fv[k], nv[k], "v", &pk) == 0 && pk.version == 7u && pk.flags == fl[k],
                  "flags %u: %s", fl[k], sv_last_error());
            if (k == NF - 1) hl5 = pk.header_len;
            CHECK(sv_snc_decode(&cl, &m, &yh, lc, fl[k], &tk, NULL) == 0 &&
                      sv_codec_decode(fv[k], nv[k], "v", &m, &cl, 0, &ok, &sk, NULL) == 0,
                  "%s", sv_last_error());
            dg[k] = sv_codec_digest(&tk);
            CHECK(sk.decoded_digest == dg[k], "a file with flags %u decodes as sv_snc_decode with them", fl[k]);
            if (!check_failures) sv_sir_free(&ok);
            sv_sparse_free(&tk);
        }
        for (int k = 1; k < NF; k++)
            CHECK(dg[k] != dg[k - 1] && dg[k] != dg[0], "flags %u change nothing here, so the checks above prove nothing",
                  fl[k]);
        CHECK(dg[3] != dg[2], "the face rule and the 6-corner completion decode alike");
        {
            sv_sirz hi = h;
            uint8_t *fi = NULL;
            size_t ni = 0;
            hi.version = 5, hi.flags = SV_SIRZ_CLOSE | SV_SIRZ_ISLANDS;
            CHECK(sv_sirz_pack(&hi, &fi, &ni) != 0 && strstr(sv_last_error(), "island"),
                  "a version 5 file with the island flip written: %s", sv_last_error());
            free(fi), fi = NULL;
            hi.flags = SV_SIRZ_CLOSE; /* then the bit set by hand (version 5: the flags at byte 61) */
            CHECK(sv_sirz_pack(&hi, &fi, &ni) == 0 && ni > 65, "%s", sv_last_error());
            if (fi) {
                fi[61] |= SV_SIRZ_ISLANDS;
                sv_put_u32(fi + ni - 4, sv_crc32(fi, ni - 4));
                CHECK(rejects(fi, ni, &m) && strstr(sv_last_error(), "island"), "the island flip in a version 5 file: %s",
                      sv_last_error());
            }
            free(fi);
        }
        uint8_t *again = NULL;
        size_t nagain = 0;
        sv_sirz ha = h;
        ha.version = 0;
        CHECK(sv_sirz_pack(&ha, &again, &nagain) == 0 && nagain == n && !memcmp(again, file, n),
              "the file packed again is not the same bytes");
        free(again);
        /* all at once (the encoder's search), sharing the network: each as on its own */
        int same = sv_snc_decode_variants(&cl, &m, &yh, lc, NF, fl, tv, NULL) == 0;
        for (int k = 0; k < NF; k++) same &= sv_codec_digest(&tv[k]) == dg[k], sv_sparse_free(&tv[k]);
        CHECK(same, "decoding the variants at once differs from decoding each: %s", sv_last_error());
        uint8_t *f5 = fv[NF - 1];
        size_t n5 = nv[NF - 1];
        /* version 7 at K = 64: K's varint at 16, the layout byte at 17 (the normalisation in
         * binary32), the flags at 18, 16 bytes of normalisation, the varints from 35 */
        enum { LAYOUT_AT = 17, FLAGS_AT = 18, VARINTS_AT = 35 };
        CHECK(f5 && (f5[LAYOUT_AT] & 0x04) && f5[FLAGS_AT] == fl[NF - 1] && hl5 > VARINTS_AT,
              "a version 7 header at K = 64 with a binary32 normalisation (layout 0x%02x, %zu bytes)",
              f5 ? f5[LAYOUT_AT] : 0, hl5);
        /* every rule on hostile counts (behind a valid CRC): the whole decode fails or
         * succeeds, never crashes (the 300-file loop below stops at the latents) */
        int decoded = 0;
        for (int t = 0; f5 && t < 24; t++) {
            uint8_t *y5 = malloc(n5);
            memcpy(y5, f5, n5);
            y5[VARINTS_AT + next() % (hl5 - VARINTS_AT)] ^= (uint8_t)(1 + next() % 255);
            sv_put_u32(y5 + n5 - 4, sv_crc32(y5, n5 - 4));
            sv_sir oy;
            if (sv_codec_decode(y5, n5, "v5", &m, &cl, (size_t)1 << 30, &oy, NULL, NULL) == 0) decoded++, sv_sir_free(&oy);
            free(y5);
        }
        printf("version 7 with corrupt counts behind a valid CRC: %d of 24 decoded\n", decoded);
        int cuts = 1;
        for (size_t cut = 0; f5 && cut < hl5 + 8; cut++) cuts &= rejects(f5, cut, &m);
        CHECK(cuts, "every truncation of a version 7 file rejected");
        if (f5) {
            f5[LAYOUT_AT] |= 0x80; /* the layout byte's unused bit */
            sv_put_u32(f5 + n5 - 4, sv_crc32(f5, n5 - 4));
            CHECK(rejects(f5, n5, &m) && strstr(sv_last_error(), "layout"), "unknown layout bit: %s", sv_last_error());
            f5[LAYOUT_AT] &= 0x7F;
            f5[FLAGS_AT] |= (uint8_t)(SV_SIRZ_FLAGS_KNOWN + 1); /* the first bit past the known ones */
            sv_put_u32(f5 + n5 - 4, sv_crc32(f5, n5 - 4));
            CHECK(rejects(f5, n5, &m) && strstr(sv_last_error(), "decoder flags"), "unknown flag: %s", sv_last_error());
        }
        /* a normalisation that is not binary32 and a band other than 1 are stored whole (16
         * and 8 bytes more), exactly; the older layouts are still written and read (version 5:
         * the same streams after a 61-byte fixed part) */
        {
            sv_sirz hw = h, pw;
            hw.version = 0, hw.center[0] += 1e-9, hw.band = 1.5;
            uint8_t *fw = NULL;
            size_t nw = 0;
            CHECK(sv_sirz_pack(&hw, &fw, &nw) == 0 && nw == n + 24 && sv_sirz_parse(fw, nw, "w", &pw) == 0 &&
                      pw.center[0] == hw.center[0] && pw.center[1] == h.center[1] && pw.scale == h.scale &&
                      pw.band == 1.5 && pw.coords_len == h.coords_len && pw.feats_len == h.feats_len,
                  "a version 7 file with an f64 normalisation and band 1.5: %zu bytes of %zu + 24 (%s)", nw, n,
                  sv_last_error());
            free(fw), fw = NULL;
            hw = h, hw.version = 5;
            sv_sir ow;
            sv_codec_stats sw;
            CHECK(sv_sirz_pack(&hw, &fw, &nw) == 0 && sv_sirz_parse(fw, nw, "v5", &pw) == 0 && pw.version == 5 &&
                      pw.header_len > 61 && nw - pw.header_len == n - hl &&
                      sv_codec_decode(fw, nw, "v5", &m, &cl, 0, &ow, &sw, NULL) == 0,
                  "version 5: %s", sv_last_error());
            if (!check_failures) sv_sir_free(&ow);
            free(fw);
        }
        sv_sirz h4 = h;
        h4.version = 4;
        CHECK(sv_sirz_pack(&h4, &bad, &nbad) != 0 && !bad, "a flag packed into version 4");
        for (int k = 0; k < NF; k++) free(fv[k]);
    }
    /* behind a valid CRC: corrupt streams and counts must fail or decode, never crash */
    int survived = 0;
    for (int t = 0; t < 300; t++) {
        memcpy(x, file, n);
        size_t at = t < 40 ? 16 + next() % (hl - 16) : hl + next() % (n - 4 - hl); /* K, layout, counts, lengths */
        x[at] ^= (uint8_t)(1 + next() % 255);
        sv_put_u32(x + n - 4, sv_crc32(x, n - 4));
        survived += !rejects(x, n, &m);
    }
    printf("corrupt payloads behind a valid CRC: %d of 300 decoded (to other latents)\n", survived);
    CHECK(sv_snc_model_init(&other, &m.arch, 2) == 0, "%s", sv_last_error());
    CHECK(rejects(file, n, &other) && strstr(sv_last_error(), "model"), "model mismatch: %s", sv_last_error());
    sv_sir empty = sir;
    empty.n = 0;
    uint8_t *e = NULL;
    size_t en = 0;
    CHECK(sv_codec_encode(&empty, &m, &cl, 0.0, &e, &en, NULL) != 0, "empty input accepted");

    /* versions 3 (fixed-width header), 2 (also static feature tables) and 1 (also no rate
     * field): the same latents */
    {
        sv_sirz h3 = h;
        h3.version = 3, h3.flags = 0; /* decoder flags came with version 5 */
        uint8_t *v3 = NULL;
        size_t n3 = 0;
        CHECK(sv_sirz_pack(&h3, &v3, &n3) == 0, "%s", sv_last_error());
        sv_sirz hv3;
        sv_sparse yv3;
        CHECK(sv_codec_decode_latents(v3, n3, "v3", &m, &hv3, &yv3, fcounts, NULL) == 0, "version 3: %s", sv_last_error());
        if (!check_failures) {
            CHECK(hv3.version == 3 && hv3.id_len == 32 && yv3.n == yh.n &&
                      !memcmp(yv3.feats, yh.feats, yh.n * 16 * sizeof *yh.feats),
                  "version 3 decodes to the same latents");
            printf("header: version 3 %zu bytes, version 7 %zu bytes\n", hv3.header_len, hl);
            CHECK(n3 - n == hv3.header_len - hl, "only the header differs (%zu and %zu bytes)", n3, n);
            sv_sparse_free(&yv3);
        }
        free(v3);
    }
    {
        size_t nl = yh.n, n2 = 0, fl = 0;
        int32_t *s2 = malloc(nl * 16 * sizeof *s2);
        float ig[SV_SNC_MAX_WIDTH];
        CHECK(sv_codec_gains(&m, sv_codec_rate_of(h.rate), NULL, ig) == 0, "%s", sv_last_error());
        for (size_t i = 0; i < nl * 16; i++) s2[i] = sv_codec_symbol(yh.feats[i] / ig[i % 16]);
        uint8_t *f2 = NULL, *v2 = NULL;
        sv_sirz h2 = h;
        h2.version = 2, h2.flags = 0;
        CHECK(sv_latent_encode(&m, SV_LATENT_STATIC, yh.coords, s2, nl, &f2, &fl) == 0, "%s", sv_last_error());
        h2.feats = f2, h2.feats_len = fl;
        CHECK(sv_sirz_pack(&h2, &v2, &n2) == 0, "%s", sv_last_error());
        sv_sirz hv;
        sv_sparse yv;
        CHECK(sv_codec_decode_latents(v2, n2, "v2", &m, &hv, &yv, fcounts, NULL) == 0, "version 2: %s", sv_last_error());
        if (!check_failures) {
            CHECK(hv.version == 2 && yv.n == yh.n && !memcmp(yv.feats, yh.feats, yh.n * 16 * sizeof *yh.feats),
                  "version 2 decodes to the same latents");
            printf("feature stream: version 2 (static tables) %zu bytes, version 3 (context) %zu bytes\n", fl, h.feats_len);
            sv_sparse_free(&yv);
        }
        size_t at = hv.header_len - 4, n1 = n2 - 4;
        uint8_t *v1 = malloc(n1);
        memcpy(v1, v2, at), memcpy(v1 + at, v2 + at + 4, n2 - at - 4);
        free(s2), free(f2), free(v2);
        sv_put_u32(v1 + 4, 1), sv_put_u32(v1 + 8, (uint32_t)at);
        sv_put_u32(v1 + n1 - 4, sv_crc32(v1, n1 - 4));
        sv_sirz h1;
        sv_sparse y1;
        CHECK(sv_codec_decode_latents(v1, n1, "v1", &m, &h1, &y1, fcounts, NULL) == 0, "version 1: %s", sv_last_error());
        if (!check_failures) {
            CHECK(y1.n == yh.n && !memcmp(y1.feats, yh.feats, yh.n * 16 * sizeof *yh.feats) && h1.rate == 0,
                  "version 1 decodes to the same latents");
            sv_sparse_free(&y1);
        }
        free(v1);
    }

    /* a variable-rate model: rows with gains 0.3, 1 and 3 (inverse gains their inverses) */
    sv_snc_model vr;
    CHECK(sv_model_open(NULL, &vr) == 0 && sv_snc_model_set_rates(&vr, 3) == 0, "%s", sv_last_error());
    static const float row_gain[3] = {0.3f, 1.0f, 3.0f};
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 16; c++) vr.gain[r * 16 + c] = row_gain[r], vr.igain[r * 16 + c] = 1.0f / row_gain[r];
    CHECK(sv_snc_model_refresh_id(&vr) == 0, "%s", sv_last_error());
    size_t prev = 0;
    static const double rates[4] = {0.0, 1.0, 1.5, 2.0};
    for (int k = 0; k < 4 && !check_failures; k++) {
        uint8_t *f = NULL;
        size_t fn = 0;
        CHECK(sv_codec_encode(&sir, &vr, &cl, rates[k], &f, &fn, NULL) == 0, "%s", sv_last_error());
        sv_sirz hv;
        sv_sparse yv;
        CHECK(sv_codec_decode_latents(f, fn, "vr", &vr, &hv, &yv, fcounts, NULL) == 0, "%s", sv_last_error());
        if (check_failures) break;
        float g[16], ig[16];
        CHECK(sv_snc_rate_gains(&vr, rates[k], g, ig) == 0, "%s", sv_last_error());
        int exact = yv.n == y.n && hv.rate == (uint32_t)(rates[k] * SV_SIRZ_RATE_ONE);
        sv_sparse y0;
        CHECK(sv_snc_encode(&cl, &vr, &in, &y0, counts) == 0, "%s", sv_last_error());
        for (size_t i = 0; exact && i < y.n * 16; i++)
            exact = yv.feats[i] == nearbyintf(y0.feats[i] * g[i % 16]) * ig[i % 16];
        CHECK(exact, "rate %g: the decoder's input is round(y g) ig", rates[k]);
        printf("variable rate %.1f: %zu bytes\n", rates[k], fn);
        CHECK(fn > prev, "rate %g: %zu bytes, not more than %zu at the rate below", rates[k], fn, prev);
        prev = fn;
        if (k == 3) { /* a rate past the last row, behind a valid CRC */
            sv_sirz hr = hv;
            hr.version = 0, hr.rate = 2 * SV_SIRZ_RATE_ONE + 1;
            uint8_t *fr = NULL;
            size_t frn = 0;
            CHECK(sv_sirz_pack(&hr, &fr, &frn) == 0, "%s", sv_last_error());
            CHECK(rejects(fr, frn, &vr) && strstr(sv_last_error(), "rate"), "rate field out of range: %s", sv_last_error());
            free(fr);
        }
        sv_sparse_free(&yv), sv_sparse_free(&y0);
        free(f);
    }
    CHECK(sv_codec_encode(&sir, &vr, &cl, 2.5, &e, &en, NULL) != 0 && strstr(sv_last_error(), "rate"),
          "rate past the rows accepted");
    sv_snc_model_free(&vr);

    /* a bomb: every latent cell of a K = 256 grid (64^3 of them, all-zero features: a small
     * file), each level keeping 8x the one above */
    {
        size_t side = 64, nl = side * side * side;
        int32_t *c = malloc(nl * 3 * sizeof *c), *sym = calloc(nl * 16, sizeof *sym);
        for (size_t i = 0; i < nl; i++)
            c[3 * i] = (int32_t)(i / (side * side)), c[3 * i + 1] = (int32_t)(i / side % side), c[3 * i + 2] = (int32_t)(i % side);
        uint8_t *cs = NULL, *fs = NULL, *bomb = NULL;
        size_t clen = 0, fl = 0, bn = 0;
        CHECK(sv_octree_encode(c, nl, &cs, &clen) == 0 && sv_latent_encode(&m, SV_LATENT_CONTEXT, c, sym, nl, &fs, &fl) == 0, "%s", sv_last_error());
        sv_sirz bh = h;
        bh.res = 256, bh.nlatent = nl, bh.counts[1] = 8 * nl, bh.counts[0] = 64 * nl, bh.rate = 0;
        bh.coords = cs, bh.coords_len = clen, bh.feats = fs, bh.feats_len = fl;
        CHECK(sv_sirz_pack(&bh, &bomb, &bn) == 0, "%s", sv_last_error());
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        sv_sir bo;
        int brc = sv_codec_decode(bomb, bn, "bomb", &m, &cl, (size_t)1 << 30, &bo, NULL, NULL);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double secs = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
        printf("bomb: %zu-byte file, %zu latents: %s (%.3f s)\n", bn, nl, brc ? sv_last_error() : "decoded", secs);
        CHECK(brc != 0 && strstr(sv_last_error(), "MiB"), "a decompression bomb was not refused");
        CHECK(secs < 1.0, "refusing the bomb took %.2f s", secs);
        if (!brc) sv_sir_free(&bo);
        free(c), free(sym), free(cs), free(fs), free(bomb);
    }

    free(x), free(file);
    sv_sparse_free(&in), sv_sparse_free(&y), sv_sparse_free(&yh);
    sv_snc_model_free(&m), sv_snc_model_free(&other);
    sv_sir_free(&sir);
    sv_cl_nn_free(&nn);
    sv_cl_close(&dev);
    return check_result("test_codec");
}
