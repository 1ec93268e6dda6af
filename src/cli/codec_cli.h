/* What `compress` and `decompress` share with their sequence forms (cmd_sequence.c). */
#ifndef SIRVDB_CODEC_CLI_H
#define SIRVDB_CODEC_CLI_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "backend.h"
#include "codec.h"
#include "surface.h"

/* The --device and --model help, with the shipped models' names. */
void codec_common_help(void);
/* Says so when the model is the untrained placeholder. */
void codec_model_note(const char *name);
/* --model and --device: returns 1 if argv[*i] was one, 0 if not, -1 on error. */
int codec_common_option(const char *cmd, int argc, char **argv, int *i, const char **model, const char **device);
/* 0 if rate is one of m's rate positions, else a usage error (returns 2). */
int codec_rate_check(const char *cmd, const sv_snc_model *m, double rate);
/* The encode at an effort: the codec's up to 2 (the encoder network in tiles where it
 * would need more than max_memory, 0: half the machine; the file's decoder in tiles where
 * it would need more than decode_memory, 0: sv_codec_pack's default), with latent refinement (which
 * needs the backward ops) above, priced by the curve along K when path (the input sir was
 * made from) is given, and from the row below rate where that is cheaper along K when
 * lower_rate (rate is the model's default: sv_refine_opts); info (NULL: quiet) gets
 * refinement's figures. */
int codec_encode_at_effort(const char *path, const sv_sir *sir, const sv_snc_model *m, sv_backend *b, double rate,
                           int lower_rate, int effort, size_t max_memory, size_t decode_memory, int progress, FILE *info,
                           uint8_t **buf, size_t *n, sv_codec_stats *st);

/* A range of frame numbers, both ends included (--frames A-B, --frame I). */
typedef struct seq_range {
    int given;
    uint32_t lo, hi;
} seq_range;

/* Parses "A-B" or "A" (0 .. 10^9) into r; a usage error (returns 2) otherwise, else 0. */
int seq_range_parse(const char *cmd, const char *opt, const char *s, seq_range *r);

/* 1 if a compress input names a sequence: a frame pattern (cache.%04d.vdb, cache.####.vdb)
 * or a folder. */
int seq_is_sequence_input(const char *path);

typedef struct seq_compress_opts {
    const char *model, *device;
    int res, effort, quiet, progress;
    double rate; /* < 0: the model's default */
    seq_range frames;
    int fit_decoder; /* fit the decoder to the frames and send the update (fit.h) */
    int fit_steps;   /* its gradient steps; 0: sv_fit_defaults' */
    uint32_t key_interval; /* every key_interval-th frame is coded alone; the others may be predicted */
} seq_compress_opts;

/* The default key-frame interval of a sequence: decoding a frame entropy-decodes at most
 * this many frames' latents (milliseconds each; the network runs on the one asked for). */
#define SEQ_KEY_INTERVAL 32

/* compress IN-PATTERN|FOLDER OUT.sirs: every frame on one grid (the union of the frames'
 * boxes), one at a time, into a sequence file written atomically. Returns the exit status. */
int seq_compress(const char *in, const char *out, const seq_compress_opts *o);

typedef struct seq_decompress_opts {
    const char *model, *device;
    int quiet;
    size_t max_memory;
    sv_vdb_out vo;
    seq_range frames; /* --frame I or --frames A-B: only those (random access) */
} seq_decompress_opts;

/* decompress IN.sirs OUT-PATTERN: the frames asked for, each decoded and written on its
 * own. Returns the exit status. */
int seq_decompress(const char *in, const char *out, const seq_decompress_opts *o);

/* sirvdb info of a .sirs: its header and frame index. Returns 0 or -1. */
int seq_info(const char *path);

#endif
