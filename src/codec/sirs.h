/* The .sirs sequence file (format: src/codec/FORMAT_sirs.md): one grid for every frame (the
 * union of their boxes), a frame index, and each frame as a .sirz image without the fields
 * the container holds (version 2; version 1: the complete image); from version 3 a frame
 * may be predicted from the one before (its latent features coded against that frame's),
 * so that a frame is decoded after the entropy decoding of the frames back to the last
 * one coded alone (a key frame), and without the network's work on any of them. This layer packs and
 * validates the container; the frames are sirz.h's. */
#ifndef SIRVDB_SIRS_H
#define SIRVDB_SIRS_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sirz.h"

#define SV_SIRS_VERSION 4 /* 3: a predicted symbol that differs from its reference coded blind to it; 2: no frame
                            * predicted from the one before; 1: every frame a whole .sirz image */
#define SV_SIRS_FIXED_LEN 92u         /* header bytes before the frame index */
#define SV_SIRS_MAX_FRAMES 100000u    /* a bound for the index's allocation (4 days at 24 fps) */
#define SV_SIRS_MAX_FRAME_BYTES (1u << 30)
#define SV_SIRS_MIN_FRAME_BYTES 10u   /* version 2: layout, flags, 4 varints, CRC */
#define SV_SIRS_MAX_UPDATE_BYTES (64u << 20) /* a whole decoder changed costs about 0.5 MB */
#define SV_SIRS_PREDICTED (1u << 31) /* from version 3: in an index length, "predicted from the frame before" */

typedef struct sv_sirs_frame {
    uint32_t number; /* the frame's number (strictly increasing through the index) */
    uint32_t length; /* bytes of the frame as stored (version 1: its .sirz image) */
    uint64_t offset; /* where the image starts in the file (from the lengths before it) */
    uint8_t predicted; /* from version 3: its features are predicted from the frame before's latents */
} sv_sirs_frame;

typedef struct sv_sirs {
    uint32_t version;        /* as parsed; to pack: 0 for SV_SIRS_VERSION */
    uint8_t model_id[32];    /* the model every frame names */
    int res;                 /* K of every frame */
    double band;             /* B of every frame */
    double center[3], scale; /* the shared normalisation (the union of the frames' boxes) */
    uint32_t nframes;
    uint32_t update_len;     /* bytes of the decoder update (decoder_update.h; 0: the model as shipped) */
    sv_sirs_frame *frames;   /* nframes entries (malloc'd by sv_sirs_parse) */
} sv_sirs;

/* The reference of frame i's decoding: prev (the frame before's latents), marked with how
 * this file's version codes symbols that differ from it, when frame i is predicted; else NULL. */
static inline const sv_latent_frame *sv_sirs_reference(const sv_sirs *h, uint32_t i, sv_latent_frame *prev)
{
    prev->version3 = h->version < 4;
    return h->frames[i].predicted ? prev : NULL;
}

/* Bytes of the header and index for nframes frames (everything the CRC covers, and it). */
size_t sv_sirs_head_len(uint32_t nframes);

/* Writes h's header, index and CRC into out (sv_sirs_head_len bytes). The frames'
 * lengths must be set; offsets are not read. Returns 0 or -1. */
int sv_sirs_pack_head(const sv_sirs *h, uint8_t *out);

/* Parses and validates a header and index from buf (avail bytes: at least the head)
 * for a file of file_size bytes: magic, version, every field's range, increasing frame
 * numbers, the CRC, and that the frames fill the file exactly. Allocates h->frames
 * (sv_sirs_free). Errors name `what`. Returns 0 or -1. */
int sv_sirs_parse(const uint8_t *buf, size_t avail, uint64_t file_size, const char *what, sv_sirs *h);

/* Checks that a frame's parsed .sirz header agrees with the container (model, K, band,
 * normalisation). Returns 0 or -1 (an error naming what and the frame). */
int sv_sirs_check_frame(const sv_sirs *h, uint32_t index, const sv_sirz *fh, const char *what);

/* Opens path and parses its head (reading only the head). *f stays open for
 * sv_sirs_read_frame; the caller closes it and frees h. Returns 0 or -1. */
int sv_sirs_open(const char *path, sv_sirs *h, FILE **f);

/* Reads the decoder update of an open sequence into a malloc'd *buf (*n bytes; NULL and 0
 * when it has none). Its content is checked by sv_update_apply. Returns 0 or -1. */
int sv_sirs_read_update(FILE *f, const sv_sirs *h, const char *what, uint8_t **buf, size_t *n);

/* A frame's .sirz image (version 7) as the container stores it: from version 2 without
 * the fields the container holds (sv_sirz_strip). Malloc'd *out. 0 or -1. */
int sv_sirs_store_frame(const uint8_t *img, size_t n, uint8_t **out, size_t *on);

/* The .sirz image of frame `index` from its stored bytes (h->version's layout), parsed
 * and checked against the container. Malloc'd *img. Errors name what. 0 or -1. */
int sv_sirs_whole_frame(const sv_sirs *h, uint32_t index, const uint8_t *stored, size_t sn, const char *what,
                        uint8_t **img, size_t *n);

/* Reads frame `index` of an open sequence into a malloc'd *buf (*n bytes), as its whole
 * .sirz image checked to belong to the container (sv_sirs_whole_frame). Returns 0 or -1. */
int sv_sirs_read_frame(FILE *f, const sv_sirs *h, uint32_t index, const char *what, uint8_t **buf, size_t *n);

/* The index of the frame numbered `number`, or -1. */
long sv_sirs_find(const sv_sirs *h, uint32_t number);

/* 1 if the first bytes of a file (n of them) are a .sirs magic. */
int sv_sirs_sniff(const uint8_t *buf, size_t n);

/* Frees the index and zeroes the struct. */
void sv_sirs_free(sv_sirs *h);

#endif
