/* The .sirs container (src/codec/FORMAT_sirs.md). As in sirz.c every byte is hostile:
 * the frame count is bounded before the index is allocated, the frames must fill the
 * file exactly (the size comes from the file system, not the header), and each frame is
 * a .sirz that must agree with the container before it is decoded. */
#include "sirs.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "bytes.h"
#include "checksum.h"
#include "error.h"
#include "sir.h"

size_t sv_sirs_head_len(uint32_t nframes) { return SV_SIRS_FIXED_LEN + 8u * (size_t)nframes + 4u; }

int sv_sirs_sniff(const uint8_t *buf, size_t n) { return n >= 4 && !memcmp(buf, "SIRS", 4); }

int sv_sirs_pack_head(const sv_sirs *h, uint8_t *b)
{
    if (h->nframes < 1 || h->nframes > SV_SIRS_MAX_FRAMES) return sv_fail("sirs: %u frames", h->nframes);
    uint32_t version = h->version ? h->version : SV_SIRS_VERSION;
    if (version < 1 || version > SV_SIRS_VERSION) return sv_fail("sirs: cannot write version %u", version);
    memcpy(b, "SIRS", 4);
    sv_put_u32(b + 4, version);
    memcpy(b + 8, h->model_id, 32);
    sv_sirz_put_grid(b + 40, h->res, h->band, h->center, h->scale);
    sv_put_u32(b + 84, h->nframes);
    sv_put_u32(b + 88, h->update_len);
    uint8_t *p = b + SV_SIRS_FIXED_LEN;
    for (uint32_t i = 0; i < h->nframes; i++, p += 8) {
        const sv_sirs_frame *fr = &h->frames[i];
        if (fr->length > SV_SIRS_MAX_FRAME_BYTES || (fr->predicted && (version < 3 || i == 0)))
            return sv_fail("sirs: frame %u cannot be written (%u bytes%s)", fr->number, fr->length,
                           fr->predicted ? ", predicted" : "");
        sv_put_u32(p, fr->number);
        sv_put_u32(p + 4, fr->length | (fr->predicted ? SV_SIRS_PREDICTED : 0u));
    }
    sv_put_u32(p, sv_crc32(b, (size_t)(p - b)));
    return 0;
}

void sv_sirs_free(sv_sirs *h)
{
    free(h->frames);
    memset(h, 0, sizeof *h);
}

int sv_sirs_parse(const uint8_t *buf, size_t avail, uint64_t file_size, const char *what, sv_sirs *h)
{
    memset(h, 0, sizeof *h);
    if (avail < 8 || memcmp(buf, "SIRS", 4) != 0) return sv_fail("%s: not a sirvdb sequence file (bad magic)", what);
    uint32_t version = sv_get_u32(buf + 4);
    if (version < 1 || version > SV_SIRS_VERSION)
        return sv_fail("%s: sequence format version %u, this sirvdb reads versions 1 to %d", what, version, SV_SIRS_VERSION);
    if (avail < SV_SIRS_FIXED_LEN) return sv_fail("%s: truncated header (%zu bytes)", what, avail);
    h->version = version;
    memcpy(h->model_id, buf + 8, 32);
    if (sv_sirz_get_grid(buf + 40, what, &h->res, &h->band, h->center, &h->scale)) return -1;
    h->nframes = sv_get_u32(buf + 84);
    if (h->nframes < 1 || h->nframes > SV_SIRS_MAX_FRAMES)
        return sv_fail("%s: %u frames, out of range 1..%u (corrupt header)", what, h->nframes, SV_SIRS_MAX_FRAMES);
    h->update_len = sv_get_u32(buf + 88);
    if (h->update_len > SV_SIRS_MAX_UPDATE_BYTES)
        return sv_fail("%s: a decoder update of %u bytes (corrupt header)", what, h->update_len);
    size_t head = sv_sirs_head_len(h->nframes);
    if (file_size < head || avail < head)
        return sv_fail("%s: truncated frame index (%llu bytes, the header needs %zu)", what,
                       (unsigned long long)(file_size < avail ? file_size : avail), head);
    if (sv_crc32(buf, head - 4) != sv_get_u32(buf + head - 4))
        return sv_fail("%s: CRC mismatch in the header or frame index (corrupt file)", what);
    h->frames = malloc(h->nframes * sizeof *h->frames);
    if (!h->frames) return sv_fail("out of memory for %u frames", h->nframes);
    uint64_t at = head + h->update_len;
    const size_t min_frame = h->version >= 2 ? SV_SIRS_MIN_FRAME_BYTES : SV_SIRZ_MIN_LEN;
    for (uint32_t i = 0; i < h->nframes; i++) {
        const uint8_t *p = buf + SV_SIRS_FIXED_LEN + 8u * i;
        sv_sirs_frame *fr = &h->frames[i];
        fr->number = sv_get_u32(p);
        fr->length = sv_get_u32(p + 4);
        fr->offset = at;
        fr->predicted = 0;
        if (h->version >= 3) fr->predicted = (fr->length & SV_SIRS_PREDICTED) != 0, fr->length &= ~SV_SIRS_PREDICTED;
        if (fr->predicted && i == 0) {
            sv_fail("%s: the first frame is predicted from none (corrupt index)", what);
            goto bad;
        }
        if (i > 0 && fr->number <= h->frames[i - 1].number) {
            sv_fail("%s: frame numbers not increasing (%u after %u; corrupt index)", what, fr->number,
                    h->frames[i - 1].number);
            goto bad;
        }
        if (fr->length < min_frame || fr->length > SV_SIRS_MAX_FRAME_BYTES) {
            sv_fail("%s: frame %u is %u bytes (corrupt index)", what, fr->number, fr->length);
            goto bad;
        }
        at += fr->length;
    }
    if (at != file_size) {
        sv_fail("%s: %s (%llu bytes, the index says %llu)", what, file_size < at ? "truncated" : "trailing bytes",
                (unsigned long long)file_size, (unsigned long long)at);
        goto bad;
    }
    return 0;
bad:
    sv_sirs_free(h);
    return -1;
}

int sv_sirs_check_frame(const sv_sirs *h, uint32_t index, const sv_sirz *fh, const char *what)
{
    int same = sv_sirz_names_model(fh, h->model_id) && fh->res == h->res && fh->band == h->band &&
               fh->scale == h->scale;
    for (int d = 0; d < 3; d++) same = same && fh->center[d] == h->center[d];
    if (!same)
        return sv_fail("%s: frame %u disagrees with the sequence's model or grid (corrupt file)", what,
                       h->frames[index].number);
    return 0;
}

long sv_sirs_find(const sv_sirs *h, uint32_t number)
{
    size_t lo = 0, hi = h->nframes; /* the numbers increase: bisect */
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (h->frames[mid].number < number) lo = mid + 1;
        else hi = mid;
    }
    return lo < h->nframes && h->frames[lo].number == number ? (long)lo : -1;
}

int sv_sirs_open(const char *path, sv_sirs *h, FILE **out)
{
    memset(h, 0, sizeof *h);
    *out = NULL;
    FILE *f = fopen(path, "rb");
    if (!f) return sv_fail("%s: cannot open: %s", path, strerror(errno));
    struct stat sb;
    if (fstat(fileno(f), &sb) != 0 || !S_ISREG(sb.st_mode)) {
        fclose(f);
        return sv_fail("%s: not a regular file", path);
    }
    uint8_t fixed[SV_SIRS_FIXED_LEN];
    size_t got = fread(fixed, 1, sizeof fixed, f);
    uint32_t nframes = got == sizeof fixed ? sv_get_u32(fixed + 84) : 0;
    if (got < sizeof fixed || !sv_sirs_sniff(fixed, got) || nframes < 1 || nframes > SV_SIRS_MAX_FRAMES) {
        int rc = sv_sirs_parse(fixed, got, (uint64_t)sb.st_size, path, h); /* names the problem */
        if (rc == 0) sv_sirs_free(h), sv_fail("%s: truncated", path);
        fclose(f);
        return -1;
    }
    size_t head = sv_sirs_head_len(nframes);
    if ((uint64_t)sb.st_size < head) {
        fclose(f);
        return sv_fail("%s: truncated frame index (%lld bytes, the header needs %zu)", path, (long long)sb.st_size, head);
    }
    uint8_t *b = malloc(head);
    if (!b) {
        fclose(f);
        return sv_fail("out of memory for a frame index of %u frames", nframes);
    }
    memcpy(b, fixed, sizeof fixed);
    int rc = fread(b + sizeof fixed, 1, head - sizeof fixed, f) == head - sizeof fixed
                 ? sv_sirs_parse(b, head, (uint64_t)sb.st_size, path, h)
                 : sv_fail("%s: read error", path);
    free(b);
    if (rc) {
        fclose(f);
        return -1;
    }
    *out = f;
    return 0;
}

int sv_sirs_read_update(FILE *f, const sv_sirs *h, const char *what, uint8_t **buf, size_t *n)
{
    *buf = NULL, *n = 0;
    if (h->update_len == 0) return 0;
    uint8_t *b = malloc(h->update_len);
    if (!b) return sv_fail("out of memory for a decoder update of %u bytes", h->update_len);
    if (fseeko(f, (off_t)sv_sirs_head_len(h->nframes), SEEK_SET) != 0 || fread(b, 1, h->update_len, f) != h->update_len) {
        free(b);
        return sv_fail("%s: cannot read the decoder update (truncated?)", what);
    }
    *buf = b, *n = h->update_len;
    return 0;
}

int sv_sirs_store_frame(const uint8_t *img, size_t n, uint8_t **out, size_t *on)
{
    return sv_sirz_strip(img, n, out, on);
}

int sv_sirs_whole_frame(const sv_sirs *h, uint32_t index, const uint8_t *stored, size_t sn, const char *what,
                        uint8_t **img, size_t *n)
{
    *img = NULL, *n = 0;
    char name[4200];
    snprintf(name, sizeof name, "%s (frame %u)", what, h->frames[index].number);
    uint8_t *b = NULL;
    size_t bn = 0;
    if (h->version >= 2) {
        if (sv_sirz_unstrip(stored, sn, h->model_id, h->res, h->band, h->center, h->scale, name, &b, &bn)) return -1;
    } else {
        if (!(b = malloc(sn ? sn : 1))) return sv_fail("out of memory for frame %u (%zu bytes)", h->frames[index].number, sn);
        memcpy(b, stored, sn), bn = sn;
    }
    sv_sirz fh;
    if (sv_sirz_parse(b, bn, name, &fh) || sv_sirs_check_frame(h, index, &fh, what)) {
        free(b);
        return -1;
    }
    *img = b, *n = bn;
    return 0;
}

int sv_sirs_read_frame(FILE *f, const sv_sirs *h, uint32_t index, const char *what, uint8_t **buf, size_t *n)
{
    *buf = NULL, *n = 0;
    if (index >= h->nframes) return sv_fail("%s: no frame at index %u", what, index);
    const sv_sirs_frame *fr = &h->frames[index];
    uint8_t *b = malloc(fr->length);
    if (!b) return sv_fail("out of memory for frame %u (%u bytes)", fr->number, fr->length);
    if (fseeko(f, (off_t)fr->offset, SEEK_SET) != 0 || fread(b, 1, fr->length, f) != fr->length) {
        free(b);
        return sv_fail("%s: cannot read frame %u (truncated?)", what, fr->number);
    }
    int rc = sv_sirs_whole_frame(h, index, b, fr->length, what, buf, n);
    free(b);
    return rc;
}
