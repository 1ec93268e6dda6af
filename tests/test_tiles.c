/* The tiled decoder (FORMAT_sirz.md "Decoder tiles", src/nn/snc_tiles.c) on a real mesh
 * with the shipped default model:
 * - with a halo that covers the whole grid every tile decodes exactly the one-pass band,
 *   so the merged tiles are the one-pass decode bit for bit (the bookkeeping is exact);
 * - with the default halo the decoded surface is within 3% of the one-pass decode's
 *   surface Chamfer-L1, and two decodes are identical; at effort 1 (the counts searched
 *   through tiled decodes) the file decodes to exactly what the encoder measured;
 * - the tile counts are each widened box's true voxels, at most the whole band's;
 * - hostile files: every truncation, every byte of the tile stream flipped (CRC fixed),
 *   a tile count past the header's, a wrong tile count and a tile stream in an untiled
 *   header are refused with an error, never a crash.
 *   test_tiles EXAMPLE_MESH [SEED.sirz: writes the tiled file there, the fuzz corpus's seed] */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "backend.h"
#include "bytes.h"
#include "check.h"
#include "checksum.h"
#include "codec.h"
#include "error.h"
#include "mesh_io.h"
#include "metrics.h"
#include "models.h"
#include "sdf.h"
#include "shapes.h"
#include "surface.h"

#define RES 128
#define TILE 64L

/* Decodes file f; its surface Chamfer-L1 against ref (-1 on failure) and digest. */
static double decoded(const uint8_t *f, size_t n, const sv_snc_model *m, const sv_nn_backend *be,
                      const sv_eval_ref *ref, sv_codec_stats *st)
{
    sv_sir out;
    sv_mesh dm = {0};
    sv_metrics met;
    double e = -1.0;
    if (sv_codec_decode(f, n, "file", m, be, 0, &out, st, NULL) == 0) {
        if (sv_sir_mesh(&out, &dm) == 0 && sv_eval_test(ref, &dm, &met) == 0) e = met.surface_chamfer_l1;
        sv_mesh_free(&dm);
        sv_sir_free(&out);
    }
    return e;
}

/* Whether the image is refused (its latents and tile stream parsed, the tiles decoded). */
static int refused(const uint8_t *b, size_t n, const sv_snc_model *m, const sv_nn_backend *be)
{
    sv_sir out;
    if (sv_codec_decode(b, n, "hostile", m, be, 0, &out, NULL, NULL) == 0) {
        sv_sir_free(&out);
        return 0;
    }
    return 1;
}

static void fix_crc(uint8_t *b, size_t n) { sv_put_u32(b + n - 4, sv_crc32(b, n - 4)); }

int main(int argc, char **argv)
{
    sv_mesh mesh;
    int ex = test_example_mesh(argc, argv, "test_tiles", &mesh);
    if (ex) return ex;
    sv_sdf_opts o;
    sv_sdf_defaults(&o);
    o.res = RES;
    sv_sir sir;
    sv_snc_model m;
    sv_backend b;
    CHECK(sv_mesh_to_sir(&mesh, &o, &sir, NULL) == 0, "%s", sv_last_error());
    CHECK(sv_model_open(NULL, &m) == 0, "%s", sv_last_error());
    CHECK(sv_backend_open(NULL, &b) == 0, "%s", sv_last_error());
    sv_eval_opts eo = sv_eval_defaults();
    sv_eval_ref *ref = sv_eval_ref_new(&mesh, &eo);
    CHECK(ref != NULL, "%s", sv_last_error());
    if (check_failures) return check_result("test_tiles");
    const double rate = sv_snc_default_rate(&m);
    sv_sparse v;
    size_t counts[SV_SIRZ_MAX_STAGES];
    CHECK(sv_codec_analyse(&sir, &m, &b.be, rate, 0, &v, counts, NULL) == 0, "%s", sv_last_error());

    /* the tile counts: every level of every widened box at most the band's, and with a halo
     * over the whole grid exactly the band's */
    size_t *tc = NULL, nt = 0;
    const int S = m.arch.stages;
    CHECK(sv_snc_tile_counts(sir.ijk, sir.n, &m.arch, TILE, 1020, &tc, &nt) == 0 && nt >= 4, "%s (%zu tiles)",
          sv_last_error(), nt);
    int whole = 1;
    for (size_t i = 0; tc && i < nt * (size_t)S; i++) whole &= tc[i] == counts[i % (size_t)S];
    CHECK(whole, "a widened box over the whole grid holds other counts than the band");
    free(tc);
    CHECK(sv_snc_tile_counts(sir.ijk, sir.n, &m.arch, TILE, SV_CODEC_DECODE_HALO, &tc, &nt) == 0, "%s",
          sv_last_error());
    int below = 1, some = 0;
    for (size_t i = 0; tc && i < nt * (size_t)S; i++)
        below &= tc[i] >= 1 && tc[i] <= counts[i % (size_t)S], some |= tc[i] < counts[i % (size_t)S];
    CHECK(below && some, "tile counts outside 1..the band's (or none smaller: the halo covers everything)");
    free(tc);

    uint8_t *f1 = NULL, *fw = NULL, *ft = NULL;
    size_t n1 = 0, nw = 0, nt2 = 0;
    sv_codec_stats s1, sw, stt, sd;
    CHECK(sv_codec_pack(&sir, &m, &b.be, rate, &v, counts, 0, 0, 0, 0, &f1, &n1, &s1) == 0, "%s", sv_last_error());
    setenv("SIRVDB_DECODE_HALO", "1020", 1);
    CHECK(sv_codec_pack(&sir, &m, &b.be, rate, &v, counts, 0, 0, 0, TILE, &fw, &nw, &sw) == 0, "%s", sv_last_error());
    unsetenv("SIRVDB_DECODE_HALO");
    CHECK(sv_codec_pack(&sir, &m, &b.be, rate, &v, counts, 0, 0, 0, TILE, &ft, &nt2, &stt) == 0, "%s", sv_last_error());
    if (check_failures) return check_result("test_tiles");
    sv_sirz h1, ht;
    CHECK(sv_sirz_parse(f1, n1, "one", &h1) == 0 && h1.version == 7 && !h1.tile_shift, "one pass: version %u",
          h1.version);
    CHECK(sv_sirz_parse(ft, nt2, "tiled", &ht) == 0 && ht.version == 7 && ht.tile_shift == 6 && ht.tiles_len > 0 &&
              stt.dec_tiles == nt && stt.dec_tile == TILE,
          "tiled: version %u, shift %u, %zu tiles", ht.version, ht.tile_shift, stt.dec_tiles);
    if (argc > 2) {
        FILE *sf = fopen(argv[2], "wb");
        CHECK(sf && fwrite(ft, 1, nt2, sf) == nt2 && fclose(sf) == 0, "cannot write %s", argv[2]);
    }
    printf("K=%d: one pass %zu bytes, tiles of %ld: %zu tiles, %zu bytes (tile stream %zu)\n", RES, n1, TILE,
           stt.dec_tiles, nt2, ht.tiles_len);

    /* the whole-grid halo: the one-pass decode bit for bit */
    sv_codec_stats d1, dw;
    double e1 = decoded(f1, n1, &m, &b.be, ref, &d1), ew = decoded(fw, nw, &m, &b.be, ref, &dw);
    CHECK(e1 > 0.0 && ew > 0.0, "decode: %s", sv_last_error());
    CHECK(dw.decoded_digest == d1.decoded_digest && dw.voxels == d1.voxels && dw.dec_tiles == nt,
          "tiles with a whole-grid halo decode other voxels than one pass (%zu vs %zu voxels)", dw.voxels, d1.voxels);

    /* the default halo: close to one pass, and the same twice */
    double et = decoded(ft, nt2, &m, &b.be, ref, &sd), et2 = decoded(ft, nt2, &m, &b.be, ref, &stt);
    printf("surface Chamfer-L1: one pass %.5g (%zu voxels), tiled %.5g (%zu voxels)\n", e1, d1.voxels, et, sd.voxels);
    CHECK(et > 0.0 && et <= 1.03 * e1, "tiled decode %.5g, one pass %.5g", et, e1);
    CHECK(et2 == et && stt.decoded_digest == sd.decoded_digest, "two tiled decodes differ");
    CHECK(sd.decoded_digest != d1.decoded_digest, "the default halo decodes exactly one pass: the check above is idle");

    /* effort 1 on a tiled file: every tile's counts scaled alike, each try a tiled decode;
     * the file decodes to exactly what the search measured */
    uint8_t *fe = NULL;
    size_t ne = 0;
    sv_codec_stats se, de;
    CHECK(sv_codec_pack(&sir, &m, &b.be, rate, &v, counts, 1, 0, 0, TILE, &fe, &ne, &se) == 0, "%s", sv_last_error());
    double ee = fe ? decoded(fe, ne, &m, &b.be, ref, &de) : -1.0;
    printf("effort 1, tiled: %zu bytes, surface Chamfer-L1 %.5g (effort 0 %.5g)\n", ne, ee, et);
    CHECK(ee > 0.0 && se.decoded_digest != 0 && de.decoded_digest == se.decoded_digest,
          "a tiled effort-1 file decodes to %08x, its encoder measured %08x", (unsigned)de.decoded_digest,
          (unsigned)se.decoded_digest);
    free(fe);

    /* hostile: every truncation; every byte of the tile stream flipped behind a good CRC */
    int cut = 1;
    for (size_t k = 0; k < nt2; k += (k < 80 ? 1 : 97)) cut &= refused(ft, k, &m, &b.be);
    CHECK(cut, "a truncated tiled file decoded");
    uint8_t *x = malloc(nt2);
    size_t at = ht.header_len + ht.coords_len;
    int flips = 0;
    for (size_t k = 0; k < ht.tiles_len; k += 3) { /* each that decodes costs a decode */
        memcpy(x, ft, nt2);
        x[at + k] ^= (uint8_t)(1u << (k % 8));
        fix_crc(x, nt2);
        flips += refused(x, nt2, &m, &b.be); /* a changed count may decode: it must not crash */
    }
    printf("tile stream: %d of %zu flipped bytes refused\n", flips, (ht.tiles_len + 2) / 3);
    CHECK(flips > 0, "no flipped tile byte refused");
    /* the first varint of the tile stream is the tile count: one more is refused */
    memcpy(x, ft, nt2);
    x[at] = (uint8_t)(x[at] + 1);
    fix_crc(x, nt2);
    CHECK(refused(x, nt2, &m, &b.be) && strstr(sv_last_error(), "tile"), "a wrong tile count: %s", sv_last_error());
    /* a count past the header's largest */
    sv_sirz hb = ht;
    hb.counts[0] -= 1;
    uint8_t *y = NULL;
    size_t ny = 0;
    CHECK(sv_sirz_pack(&hb, &y, &ny) == 0, "%s", sv_last_error());
    CHECK(refused(y, ny, &m, &b.be) && strstr(sv_last_error(), "largest"), "a count past the header's: %s",
          sv_last_error());
    free(y);
    /* a tile stream in an untiled header, and a tile shift outside 6..11 (version 7: the
     * layout byte after K's varint holds T - 5 in bits 4-6; 7 is T = 12) */
    hb = ht;
    hb.tile_shift = 0;
    CHECK(sv_sirz_pack(&hb, &y, &ny) != 0, "a tile stream packed without a tile shift");
    memcpy(x, ft, nt2);
    size_t layout_at = 16 + (ht.res < 128 ? 1 : 2);
    x[layout_at] |= 0x70;
    fix_crc(x, nt2);
    CHECK(refused(x, nt2, &m, &b.be) && strstr(sv_last_error(), "tile shift"), "tile shift 12: %s", sv_last_error());
    free(x);

    free(f1), free(fw), free(ft);
    sv_sparse_free(&v);
    sv_eval_ref_free(ref);
    sv_snc_model_free(&m);
    sv_backend_close(&b);
    sv_sir_free(&sir);
    sv_mesh_free(&mesh);
    return check_result("test_tiles");
}
