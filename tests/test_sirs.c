/* The .sirs sequence container (src/codec/sirs.c), versions 1 (whole .sirz frames), 2
 * (frames without what the container holds, with a binary32 or an f64 normalisation) and 3
 * (some frames flagged as predicted from the frame before, in their index lengths): a
 * round trip through a file, random access to every frame (the same .sirz image back, byte
 * for byte), and rejection of every damaged head byte, every truncation, trailing bytes, a
 * damaged frame and a frame made on another grid than the container's. The frames are
 * real .sirz images (sv_sirz_pack) with made-up streams: the container never decodes them. */
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "bytes.h"
#include "check.h"
#include "checksum.h"
#include "error.h"
#include "sirs.h"

#define NF 5

static double center0 = 0.25; /* 0.1: a normalisation that is not binary32 */

static uint8_t *frame_image(int i, int res, size_t *n)
{
    uint8_t coords[40], feats[200];
    for (size_t k = 0; k < sizeof coords; k++) coords[k] = (uint8_t)(k * 7 + i);
    for (size_t k = 0; k < sizeof feats; k++) feats[k] = (uint8_t)(k * 13 + 3 * i);
    sv_sirz h;
    memset(&h, 0, sizeof h);
    memset(h.model_id, 0xA5, 32);
    h.res = res, h.band = 1.0, h.center[0] = center0, h.center[1] = -1.5, h.center[2] = 3.0, h.scale = 2.5;
    h.stages = 2, h.nlatent = 10 + (uint64_t)i, h.counts[1] = 40, h.counts[0] = 200;
    h.coords = coords, h.coords_len = sizeof coords - (size_t)i;
    h.feats = feats, h.feats_len = sizeof feats - 3 * (size_t)i;
    uint8_t *b;
    if (sv_sirz_pack(&h, &b, n)) return NULL;
    return b;
}

/* The whole file image (format version) of NF frames numbered 10, 12, ...; frame `odd`
 * (or -1) made at K = 96. */
static uint8_t *sequence_image(uint32_t version, int odd, size_t *total)
{
    sv_sirs h;
    memset(&h, 0, sizeof h);
    h.version = version;
    memset(h.model_id, 0xA5, 32);
    h.res = 64, h.band = 1.0, h.center[0] = center0, h.center[1] = -1.5, h.center[2] = 3.0, h.scale = 2.5;
    h.nframes = NF;
    sv_sirs_frame fr[NF];
    memset(fr, 0, sizeof fr);
    h.frames = fr;
    uint8_t *img[NF];
    size_t len[NF], sum = sv_sirs_head_len(NF);
    for (int i = 0; i < NF; i++) {
        img[i] = frame_image(i, i == odd ? 96 : 64, &len[i]);
        if (version >= 2) { /* stored without the container's fields */
            uint8_t *st = NULL;
            size_t sn = 0;
            if (sv_sirs_store_frame(img[i], len[i], &st, &sn)) abort();
            free(img[i]), img[i] = st, len[i] = sn;
        }
        fr[i].number = 10 + 2 * (uint32_t)i, fr[i].length = (uint32_t)len[i];
        fr[i].predicted = version >= 3 && i % 2;
        sum += len[i];
    }
    uint8_t *b = malloc(sum);
    if (sv_sirs_pack_head(&h, b)) abort();
    size_t at = sv_sirs_head_len(NF);
    for (int i = 0; i < NF; i++) {
        memcpy(b + at, img[i], len[i]);
        at += len[i];
        free(img[i]);
    }
    *total = sum;
    return b;
}

static void write_image(const char *path, const uint8_t *b, size_t n)
{
    FILE *f = fopen(path, "wb");
    fwrite(b, 1, n, f);
    fclose(f);
}

/* Opens path and reads every frame: 0 when all of it is accepted. */
static int read_all(const char *path)
{
    sv_sirs h;
    FILE *f;
    if (sv_sirs_open(path, &h, &f)) return -1;
    int rc = 0;
    for (uint32_t i = 0; i < h.nframes && !rc; i++) {
        uint8_t *b;
        size_t n;
        rc = sv_sirs_read_frame(f, &h, i, path, &b, &n);
        if (!rc) free(b);
    }
    fclose(f);
    sv_sirs_free(&h);
    return rc;
}

static void check_version(const char *path, uint32_t version)
{
    size_t n;
    uint8_t *img = sequence_image(version, -1, &n);

    /* round trip and random access */
    write_image(path, img, n);
    sv_sirs h;
    FILE *f;
    CHECK(sv_sirs_open(path, &h, &f) == 0, "version %u: %s", version, sv_last_error());
    CHECK(h.version == version && h.nframes == NF && h.res == 64 && h.band == 1.0 && h.scale == 2.5 &&
              h.center[0] == center0 && h.center[1] == -1.5,
          "header (version %u)", version);
    for (int i = NF - 1; i >= 0; i--) { /* backwards: every frame alone, from the index */
        uint8_t *b;
        size_t len, want;
        uint8_t *ref = frame_image(i, 64, &want);
        CHECK(sv_sirs_read_frame(f, &h, (uint32_t)i, path, &b, &len) == 0, "frame %d: %s", i, sv_last_error());
        CHECK(len == want && !memcmp(b, ref, len), "version %u, frame %d: the image written", version, i);
        CHECK(version < 2 || h.frames[i].length + 16 + 1 + (center0 == 0.25 ? 16 : 32) == want,
              "version 2 stores frame %d in %u bytes of %zu", i, h.frames[i].length, want);
        CHECK(sv_sirs_find(&h, 10 + 2 * (uint32_t)i) == i, "find %d", i);
        CHECK(h.frames[i].predicted == (version >= 3 && i % 2), "version %u, frame %d: predicted %u", version, i,
              h.frames[i].predicted);
        free(b);
        free(ref);
    }
    CHECK(sv_sirs_find(&h, 11) == -1 && sv_sirs_find(&h, 0) == -1 && sv_sirs_find(&h, 99) == -1, "find absent");
    fclose(f);
    sv_sirs_free(&h);

    /* every byte of the head flipped: refused on open (the CRC, or a field before it) */
    size_t head = sv_sirs_head_len(NF);
    int accepted = 0;
    for (size_t k = 0; k < head; k++) {
        img[k] ^= 0x10;
        write_image(path, img, n);
        if (sv_sirs_open(path, &h, &f) == 0) accepted++, fclose(f), sv_sirs_free(&h);
        img[k] ^= 0x10;
    }
    CHECK(accepted == 0, "version %u: %d damaged head bytes accepted", version, accepted);

    /* every truncation and a trailing byte: refused on open */
    accepted = 0;
    for (size_t len = 0; len < n; len += (len < head + 8 ? 1 : 37)) {
        write_image(path, img, len);
        if (sv_sirs_open(path, &h, &f) == 0) accepted++, fclose(f), sv_sirs_free(&h);
    }
    CHECK(accepted == 0, "version %u: %d truncations accepted", version, accepted);
    uint8_t *longer = malloc(n + 1);
    memcpy(longer, img, n);
    longer[n] = 0;
    write_image(path, longer, n + 1);
    CHECK(sv_sirs_open(path, &h, &f) != 0, "a trailing byte accepted");
    CHECK(strstr(sv_last_error(), "trailing") != NULL, "names trailing bytes: %s", sv_last_error());
    free(longer);

    /* every byte of a frame: that frame refused (its own CRC, or a field before it), the
     * others still read */
    write_image(path, img, n);
    CHECK(read_all(path) == 0, "clean file: %s", sv_last_error());
    CHECK(sv_sirs_open(path, &h, &f) == 0, "%s", sv_last_error());
    if (f) {
        const sv_sirs_frame *fr = &h.frames[1];
        accepted = 0;
        for (uint32_t k = 0; k < fr->length; k++) {
            img[fr->offset + k] ^= 0x04;
            write_image(path, img, n);
            uint8_t *b;
            size_t len;
            if (sv_sirs_read_frame(f, &h, 1, path, &b, &len) == 0) accepted++, free(b);
            CHECK(sv_sirs_read_frame(f, &h, NF - 1, path, &b, &len) == 0, "the last frame is intact: %s", sv_last_error());
            if (!check_failures) free(b);
            img[fr->offset + k] ^= 0x04;
        }
        CHECK(accepted == 0, "version %u: %d damaged frame bytes accepted", version, accepted);
        fclose(f);
        sv_sirs_free(&h);
    }
    free(img);

    /* a frame made on another grid than the container's: version 1 compares the fields,
     * version 2 puts the container's back, and the frame's CRC fails */
    img = sequence_image(version, 2, &n);
    write_image(path, img, n);
    CHECK(read_all(path) != 0 && strstr(sv_last_error(), version >= 2 ? "CRC" : "disagrees"), "a frame at another K: %s",
          sv_last_error());
    free(img);

    /* frame numbers that do not increase (CRC fixed) */
    img = sequence_image(version, -1, &n);
    sv_put_u32(img + SV_SIRS_FIXED_LEN + 8, 10);
    sv_put_u32(img + head - 4, sv_crc32(img, head - 4));
    CHECK(sv_sirs_parse(img, n, n, "t", &h) != 0 && strstr(sv_last_error(), "increasing"), "%s", sv_last_error());
    free(img);
}

int main(void)
{
    char path[64];
    snprintf(path, sizeof path, "/tmp/test_sirs_%d.sirs", (int)getpid());
    check_version(path, 1);
    check_version(path, 2);
    check_version(path, 3);
    check_version(path, 4);
    center0 = 0.1; /* not binary32: version 2 frames hold the f64 layout's flag only */
    check_version(path, 2);
    check_version(path, 3);
    check_version(path, 4);

    /* a frame count past the bound */
    sv_sirs h;
    uint8_t big[SV_SIRS_FIXED_LEN + 16] = {0};
    memcpy(big, "SIRS", 4);
    sv_put_u32(big + 4, 1);
    sv_put_u32(big + 40, 64);
    sv_put_f64(big + 44, 1.0);
    sv_put_f64(big + 76, 1.0);
    sv_put_u32(big + 84, 0xFFFFFFFFu);
    CHECK(sv_sirs_parse(big, sizeof big, 1ull << 40, "t", &h) != 0 && strstr(sv_last_error(), "frames"), "%s",
          sv_last_error());
    /* a version 5 header: refused by name */
    sv_put_u32(big + 4, 5);
    CHECK(sv_sirs_parse(big, sizeof big, 1ull << 40, "t", &h) != 0 && strstr(sv_last_error(), "version 5"), "%s",
          sv_last_error());

    /* predicted frames: never the first, never before version 3 (neither written nor read) */
    {
        size_t n;
        uint8_t *img = sequence_image(3, -1, &n);
        size_t head = sv_sirs_head_len(NF);
        uint8_t *p0 = img + SV_SIRS_FIXED_LEN + 4; /* the first frame's length */
        sv_put_u32(p0, sv_get_u32(p0) | SV_SIRS_PREDICTED);
        sv_put_u32(img + head - 4, sv_crc32(img, head - 4));
        CHECK(sv_sirs_parse(img, n, n, "t", &h) != 0 && strstr(sv_last_error(), "first frame"), "%s", sv_last_error());
        sv_put_u32(p0, sv_get_u32(p0) & ~SV_SIRS_PREDICTED);
        sv_put_u32(img + 4, 2); /* version 2 reads the flag as a length: refused as one */
        sv_put_u32(img + head - 4, sv_crc32(img, head - 4));
        CHECK(sv_sirs_parse(img, n, n, "t", &h) != 0 && strstr(sv_last_error(), "bytes"), "%s", sv_last_error());
        free(img);
        sv_sirs w;
        sv_sirs_frame fw[2] = {{10, 100, 0, 0}, {11, 100, 0, 1}};
        memset(&w, 0, sizeof w);
        w.res = 64, w.band = 1.0, w.scale = 1.0, w.nframes = 2, w.frames = fw;
        uint8_t hb[SV_SIRS_FIXED_LEN + 2 * 8 + 4];
        w.version = 2;
        CHECK(sv_sirs_pack_head(&w, hb) != 0, "version 2 written with a predicted frame");
        w.version = 3, fw[0].predicted = 1;
        CHECK(sv_sirs_pack_head(&w, hb) != 0, "the first frame written as predicted");
        fw[0].predicted = 0;
        CHECK(sv_sirs_pack_head(&w, hb) == 0, "%s", sv_last_error());
    }

    remove(path);
    return check_result("test_sirs");
}
