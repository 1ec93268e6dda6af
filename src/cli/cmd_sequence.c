/* sirvdb compress / decompress of frame sequences (.sirs, src/codec/FORMAT_sirs.md): the
 * frames of an animation or simulation cache on one grid, coded one at a time, so that
 * memory stays that of one frame however long the sequence, and any frame decodes alone. */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cli.h"
#include "codec_cli.h"
#include "decoder_update.h"
#include "error.h"
#include "fit.h"
#include "mesh_io.h"
#include "metrics.h"
#include "models.h"
#include "path_util.h"
#include "sdf.h"
#include "sirs.h"

#define MAX_FRAME_NUMBER 1000000000u
#define PATH_CAP 4096

/* ---- frame patterns: cache.%04d.vdb, cache.####.vdb ---- */

/* The frame field of a pattern: a printf integer conversion (%d, %Nd, %0Nd, N <= 9; %% is a
 * literal %) or a run of # (Houdini's and Nuke's ####: zero-padded to the run's length).
 * Parsed here rather than handed to printf, so a path can never be a format string.
 * Returns 1 with exactly one field (at, len: where; width, zero: how it prints), 0 with
 * none, -1 for anything else (two fields, another conversion). */
static int pattern_field(const char *p, size_t *at, size_t *len, int *width, int *zero)
{
    int found = 0, hashes = 0;
    for (size_t i = 0; p[i]; i++) {
        if (p[i] == '%') {
            if (p[i + 1] == '%') {
                i++;
                continue;
            }
            size_t j = i + 1;
            int z = p[j] == '0';
            if (z) j++;
            int w = 0;
            while (p[j] >= '0' && p[j] <= '9' && w < 100) w = 10 * w + (p[j++] - '0');
            if (p[j] != 'd' || w > 9 || found) return -1;
            found = 1, *at = i, *len = j + 1 - i, *width = w, *zero = z;
            i = j;
        } else if (p[i] == '#') {
            size_t j = i;
            while (p[j] == '#') j++;
            if (hashes || j - i > 9) return -1;
            hashes = 1;
            if (!found) *at = i, *len = j - i, *width = (int)(j - i), *zero = 1;
            i = j - 1;
        }
    }
    if (found && hashes) return -1; /* one kind of field per pattern */
    return found || hashes;
}

/* The path of frame `number` under a pattern with one field (%% becomes % in printf
 * patterns). Returns 0, or -1 when it does not fit cap. */
static int pattern_format(const char *p, uint32_t number, char *out, size_t cap)
{
    size_t at, len;
    int width, zero;
    if (pattern_field(p, &at, &len, &width, &zero) != 1) return sv_fail("%s: not a frame pattern", p);
    const int printf_kind = p[at] == '%';
    size_t o = 0;
    for (size_t i = 0; p[i]; i++) {
        if (o + 16 >= cap) return sv_fail("%s: the frame's path is too long", p);
        if (i == at) {
            o += (size_t)snprintf(out + o, cap - o, zero ? "%0*u" : "%*u", width, number);
            i += len - 1;
        } else if (printf_kind && p[i] == '%' && p[i + 1] == '%') {
            out[o++] = '%', i++;
        } else {
            out[o++] = p[i];
        }
    }
    out[o] = 0;
    return 0;
}

static int is_folder(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0 && S_ISDIR(sb.st_mode);
}

int seq_is_sequence_input(const char *path)
{
    size_t at, len;
    int w, z;
    if (sv_file_exists(path) && !is_folder(path)) return 0; /* a file by that very name */
    return is_folder(path) || pattern_field(path, &at, &len, &w, &z) == 1;
}

int seq_range_parse(const char *cmd, const char *opt, const char *s, seq_range *r)
{
    if (!s) return cli_usage_error(cmd, "%s needs a frame number or a range A-B", opt);
    char *end;
    errno = 0;
    unsigned long a = strtoul(s, &end, 10), b = a;
    int ok = end != s && *s >= '0' && *s <= '9' && errno == 0;
    if (ok && *end == '-') {
        const char *t = end + 1;
        b = strtoul(t, &end, 10);
        ok = end != t && *t >= '0' && *t <= '9' && errno == 0;
    }
    if (!ok || *end || a > MAX_FRAME_NUMBER || b > MAX_FRAME_NUMBER || b < a)
        return cli_usage_error(cmd, "%s '%s': expected a frame number or a range A-B (0 <= A <= B <= %u)", opt, s,
                               MAX_FRAME_NUMBER);
    r->given = 1, r->lo = (uint32_t)a, r->hi = (uint32_t)b;
    return 0;
}

/* ---- the frames of an input: a pattern over a range, a pattern's matches, a folder ---- */

typedef struct frame_list {
    size_t n;
    uint32_t *number;
    char **path;
} frame_list;

static void frame_list_free(frame_list *l)
{
    for (size_t i = 0; i < l->n; i++) free(l->path[i]);
    free(l->path);
    free(l->number);
    memset(l, 0, sizeof *l);
}

static int frame_list_add(frame_list *l, const char *path, uint32_t number, size_t *cap)
{
    if (l->n >= SV_SIRS_MAX_FRAMES) return sv_fail("more than %u frames: split the sequence", SV_SIRS_MAX_FRAMES);
    if (l->n == *cap) {
        size_t c = *cap ? 2 * *cap : 64;
        uint32_t *nn = realloc(l->number, c * sizeof *nn);
        if (nn) l->number = nn;
        char **np = nn ? realloc(l->path, c * sizeof *np) : NULL;
        if (!np) return sv_fail("out of memory listing frames");
        l->path = np, *cap = c;
    }
    if (!(l->path[l->n] = strdup(path))) return sv_fail("out of memory listing frames");
    l->number[l->n++] = number;
    return 0;
}

static int is_frame_file(const char *name)
{
    return name[0] != '.' && (sv_path_has_ext(name, ".vdb") || sv_mesh_readable_ext(name));
}

/* The frame number of a folder's file: its last run of digits before the extension. */
static int trailing_number(const char *name, uint32_t *out)
{
    const char *dot = strrchr(name, '.');
    const char *e = dot ? dot : name + strlen(name);
    const char *b = e;
    while (b > name && b[-1] >= '0' && b[-1] <= '9') b--;
    if (b == e) {
        b = e; /* none right before the extension: the last run anywhere */
        while (b > name && !(b[-1] >= '0' && b[-1] <= '9')) b--;
        e = b;
        while (b > name && b[-1] >= '0' && b[-1] <= '9') b--;
        if (b == e) return 0;
    }
    if (e - b > 9) return 0;
    uint32_t v = 0;
    for (const char *p = b; p < e; p++) v = 10 * v + (uint32_t)(*p - '0');
    *out = v;
    return 1;
}

typedef struct named {
    char *name;
    uint32_t number;
} named;

static int by_name(const void *a, const void *b) { return strcmp(((const named *)a)->name, ((const named *)b)->name); }
static int by_number(const void *a, const void *b)
{
    uint32_t x = ((const named *)a)->number, y = ((const named *)b)->number;
    return x < y ? -1 : x > y;
}

/* The frames of a folder (every mesh and .vdb in it), or of a pattern's folder (the files
 * the pattern names), numbered by their digits (a folder's without numbers, or with a
 * number twice: in name order from 0); only those in r when given. */
static int scan_frames(const char *in, const char *pattern, const seq_range *r, frame_list *l)
{
    char dir[PATH_CAP];
    const char *base_pat = NULL;
    if (pattern) {
        const char *slash = strrchr(pattern, '/');
        base_pat = slash ? slash + 1 : pattern;
        size_t dl = slash ? (size_t)(slash - pattern) : 1;
        if (dl >= sizeof dir) return sv_fail("%s: path too long", pattern);
        memcpy(dir, slash ? pattern : ".", dl), dir[dl] = 0;
        if (slash && dl == 0) strcpy(dir, "/");
        if (strchr(dir, '%') || strchr(dir, '#'))
            return sv_fail("%s: the frame number belongs in the file name, not the folder", pattern);
    } else if (snprintf(dir, sizeof dir, "%s", in) >= (int)sizeof dir) {
        return sv_fail("%s: path too long", in);
    }
    DIR *d = opendir(dir);
    if (!d) return sv_fail("%s: cannot list the folder: %s", dir, strerror(errno));
    named *e = NULL;
    size_t n = 0, cap = 0;
    int rc = 0, all_numbered = 1;
    struct dirent *de;
    while (!rc && (de = readdir(d))) {
        uint32_t num = 0;
        if (pattern) {
            /* a match is a name the pattern prints for some number: try the digits it has */
            char want[PATH_CAP];
            int match = 0;
            const char *p = de->d_name;
            while (*p && !match) {
                if (*p >= '0' && *p <= '9') {
                    uint32_t v = 0;
                    const char *q = p;
                    while (*q >= '0' && *q <= '9' && q - p < 10) v = 10 * v + (uint32_t)(*q++ - '0');
                    if (q - p < 10 && !pattern_format(base_pat, v, want, sizeof want) && !strcmp(want, de->d_name))
                        match = 1, num = v;
                    p = q;
                } else {
                    p++;
                }
            }
            if (!match) continue;
        } else {
            if (!is_frame_file(de->d_name)) continue;
            if (!trailing_number(de->d_name, &num)) all_numbered = 0;
        }
        if (n >= SV_SIRS_MAX_FRAMES) {
            rc = sv_fail("%s: more than %u frames: split the sequence", dir, SV_SIRS_MAX_FRAMES);
            break;
        }
        if (n == cap) {
            cap = cap ? 2 * cap : 64;
            named *ne = realloc(e, cap * sizeof *ne);
            if (!ne) {
                rc = sv_fail("out of memory listing %s", dir);
                break;
            }
            e = ne;
        }
        if (!(e[n].name = strdup(de->d_name))) rc = sv_fail("out of memory listing %s", dir);
        e[n++].number = num;
    }
    closedir(d);
    if (!rc && n) {
        qsort(e, n, sizeof *e, all_numbered ? by_number : by_name);
        for (size_t i = 1; i < n && all_numbered; i++)
            if (e[i].number == e[i - 1].number) all_numbered = 0;
        if (!all_numbered) {
            if (pattern) {
                rc = sv_fail("%s: two files are frame %u", pattern, e[0].number);
            } else {
                qsort(e, n, sizeof *e, by_name);
                for (size_t i = 0; i < n; i++) e[i].number = (uint32_t)i;
            }
        }
    }
    size_t lcap = 0;
    for (size_t i = 0; i < n && !rc; i++) {
        if (r->given && (e[i].number < r->lo || e[i].number > r->hi)) continue;
        char path[PATH_CAP];
        if (snprintf(path, sizeof path, "%s/%s", dir, e[i].name) >= (int)sizeof path) rc = sv_fail("%s: path too long", e[i].name);
        else rc = frame_list_add(l, path, e[i].number, &lcap);
    }
    for (size_t i = 0; i < n; i++) free(e[i].name);
    free(e);
    if (!rc && l->n == 0) {
        if (r->given) rc = sv_fail("%s: no frame in %u-%u", pattern ? pattern : in, r->lo, r->hi);
        else rc = sv_fail("%s: no frame found (%s)", pattern ? pattern : in,
                          pattern ? "no file in its folder matches it" : "no mesh or .vdb in the folder");
    }
    if (rc) frame_list_free(l);
    return rc;
}

/* The frames of a compress input: a pattern with --frames (every number must exist), a
 * pattern alone (the files it matches), or a folder. */
static int list_frames(const char *in, const seq_range *r, frame_list *l)
{
    memset(l, 0, sizeof *l);
    if (is_folder(in)) return scan_frames(in, NULL, r, l);
    size_t at, len;
    int w, z;
    if (pattern_field(in, &at, &len, &w, &z) != 1)
        return sv_fail("%s: neither a frame pattern (one %%d, %%04d or ####) nor a folder", in);
    if (!r->given) return scan_frames(in, in, r, l);
    if ((uint64_t)r->hi - r->lo + 1 > SV_SIRS_MAX_FRAMES)
        return sv_fail("--frames %u-%u: more than %u frames", r->lo, r->hi, SV_SIRS_MAX_FRAMES);
    size_t cap = 0;
    for (uint64_t f = r->lo; f <= r->hi; f++) {
        char path[PATH_CAP];
        if (pattern_format(in, (uint32_t)f, path, sizeof path) || frame_list_add(l, path, (uint32_t)f, &cap)) {
            frame_list_free(l);
            return -1;
        }
        if (!sv_file_exists(path)) {
            frame_list_free(l);
            return sv_fail("frame %llu: %s: no such file (--frames names the range to take)", (unsigned long long)f, path);
        }
    }
    return 0;
}

/* A frame's surface as a mesh in its own coordinates: the mesh, or a level set's zero
 * surface (every level set is resampled onto the sequence's grid). */
static int frame_mesh(const char *path, sv_mesh *m, size_t *nverts)
{
    *nverts = 0;
    if (sv_path_has_ext(path, ".vdb")) {
        if (sv_vdb_file_to_mesh(path, m)) return -1;
        if (m->nfaces == 0) {
            sv_mesh_free(m);
            return sv_fail("%s: the level set has no zero crossing (empty surface)", path);
        }
        return 0;
    }
    if (sv_mesh_read(path, m)) return -1;
    if (sv_mesh_validate(m, path)) {
        sv_mesh_free(m);
        return -1;
    }
    *nverts = m->nverts;
    return 0;
}

/* ---- compress ---- */

/* Frame i of the list as a SIR on the sequence's grid: a mesh (or a level set's zero
 * surface) through the SDF on the union box, or, for level sets that share one transform,
 * their own voxels on a grid over the union of their bands (no resampling). Pass 2's and
 * the fitter's source of frames. */
typedef struct frame_source {
    const frame_list *fl;
    const sv_sdf_opts *so;
    int own_voxels;        /* level sets taken at their own voxels */
    int32_t lo[3], hi[3];  /* then: the union of their band's index bounds */
} frame_source;

static int frame_sir(void *user, uint32_t i, sv_sir *out)
{
    const frame_source *fs = user;
    if (fs->own_voxels) {
        sv_levelset ls;
        if (sv_vdb_read(fs->fl->path[i], NULL, &ls)) return -1;
        int rc = sv_foreign_place(&ls, fs->so->band, fs->lo, fs->hi, out);
        sv_levelset_free(&ls);
        return rc;
    }
    sv_mesh mesh = {0};
    size_t nv;
    int rc = frame_mesh(fs->fl->path[i], &mesh, &nv);
    if (!rc) rc = sv_mesh_to_sir(&mesh, fs->so, out, NULL);
    sv_mesh_free(&mesh);
    return rc;
}

/* Whether every frame is a level set with the same transform whose band fits ours: then
 * fs gets the union of their bounds and own_voxels, and *voxel the voxel size. Reads every
 * frame once (one in memory at a time). 0, or -1 on a read error. */
static int level_sets_share_grid(const frame_list *fl, double band, frame_source *fs, double *voxel)
{
    fs->own_voxels = 0;
    for (size_t i = 0; i < fl->n; i++)
        if (!sv_path_has_ext(fl->path[i], ".vdb")) return 0;
    double x0[12];
    int fits = 1;
    for (size_t i = 0; i < fl->n && fits; i++) {
        sv_levelset ls;
        if (sv_vdb_read(fl->path[i], NULL, &ls)) return -1;
        int32_t lo[3], hi[3];
        fits = sv_foreign_bounds(&ls, band, lo, hi) == 0;
        if (i == 0) memcpy(x0, ls.xform, sizeof x0), *voxel = ls.xform[0];
        for (int k = 0; k < 12 && fits; k++) fits = fabs(ls.xform[k] - x0[k]) <= 1e-9 * x0[0];
        for (int r = 0; r < 3 && fits; r++) {
            fs->lo[r] = i == 0 || lo[r] < fs->lo[r] ? lo[r] : fs->lo[r];
            fs->hi[r] = i == 0 || hi[r] > fs->hi[r] ? hi[r] : fs->hi[r];
        }
        sv_levelset_free(&ls);
    }
    fs->own_voxels = fits && sv_foreign_res(fs->lo, fs->hi) <= SV_RES_MAX;
    return 0;
}

/* The fitter's progress on stderr, at most twice a second. */
typedef struct fit_progress {
    double next;
} fit_progress;

static void show_fit(void *user, int step, int steps, double loss)
{
    fit_progress *p = user;
    double now = sv_now();
    if (now < p->next && step < steps) return;
    fprintf(stderr, "\r  fitting the decoder: step %d/%d, loss %.5f%s", step, steps, loss, step == steps ? "\n" : "");
    p->next = now + 0.5;
}

/* --fit-decoder's measure of a candidate (sv_fit_opts.check_error): the check frames
 * decoded from their spooled files with it, against their inputs' surfaces (the surface
 * Chamfer-L1 rate control aims by), so the update is chosen on what the user gets, not on
 * the band's training loss (which on 2026-12-20 sent updates that cost more than they
 * saved). Each check frame's reference is made once and kept while the fit runs. */
typedef struct fit_check {
    const frame_list *fl;
    const sv_sirs *h; /* the frames' lengths, in spool order */
    FILE *spool;
    const char *model; /* the shipped model, reopened for each candidate */
    const sv_nn_backend *be;
    sv_mesh *meshes; /* per frame, on first use */
    sv_eval_ref **refs;
} fit_check;

static int fit_check_error(void *user, const uint8_t *update, size_t update_n, const uint32_t *idx, int n, double *err)
{
    fit_check *c = user;
    sv_snc_model cand;
    *err = INFINITY;
    if (sv_model_open(c->model, &cand)) return -1;
    int rc = update ? sv_update_apply(update, update_n, "a candidate decoder update", &cand) : 0;
    double sum = 0;
    for (int k = 0; k < n && !rc; k++) {
        uint32_t i = idx[k];
        if (!c->refs[i]) {
            sv_eval_opts eo = sv_eval_defaults();
            size_t nv;
            if ((rc = frame_mesh(c->fl->path[i], &c->meshes[i], &nv))) break;
            if (!(c->refs[i] = sv_eval_ref_new(&c->meshes[i], &eo))) {
                rc = -1;
                break;
            }
        }
        uint64_t off = 0;
        for (uint32_t j = 0; j < i; j++) off += c->h->frames[j].length;
        size_t len = c->h->frames[i].length;
        uint8_t *buf = malloc(len ? len : 1), *img = NULL;
        size_t n_img = 0;
        double e = INFINITY;
        if (!buf) rc = sv_fail("out of memory");
        else if (fseeko(c->spool, (off_t)off, SEEK_SET) != 0 || fread(buf, 1, len, c->spool) != len)
            rc = sv_fail("the frames' spool: read error");
        if (!rc) rc = sv_sirs_whole_frame(c->h, i, buf, len, "the frames' spool", &img, &n_img);
        if (!rc) rc = sv_codec_file_error(img, n_img, c->fl->path[i], &cand, c->be, c->refs[i], &e);
        free(buf), free(img);
        sum += e;
    }
    sv_snc_model_free(&cand);
    if (!rc) *err = sum / n;
    return rc;
}

static void fit_check_free(fit_check *c, uint32_t nframes)
{
    for (uint32_t i = 0; c->refs && i < nframes; i++) sv_eval_ref_free(c->refs[i]);
    for (uint32_t i = 0; c->meshes && i < nframes; i++) sv_mesh_free(&c->meshes[i]);
    free(c->refs), free(c->meshes);
}

static int write_all(FILE *f, const void *b, size_t n) { return n == 0 || fwrite(b, 1, n, f) == n ? 0 : -1; }

/* Frame i (stored: its bytes as coded alone) as it goes into the file: predicted from the
 * frame before when that is smaller and i is not a key frame (*ps, malloc'd, or NULL: the
 * stored bytes as they are). *prev holds the frame before's latents (none for i = 0),
 * then this frame's. */
static int code_frame(const sv_sirs *h, uint32_t i, const uint8_t *stored, size_t sn, const sv_snc_model *m,
                      uint32_t key_interval, sv_latent_frame *prev, uint8_t **ps, size_t *psn)
{
    uint8_t *img = NULL, *pred = NULL;
    size_t n = 0, pn = 0;
    sv_latent_frame cur = {0};
    const sv_latent_frame *ref = i % key_interval && prev->n ? prev : NULL;
    *ps = NULL, *psn = 0;
    int rc = sv_sirs_whole_frame(h, i, stored, sn, "a frame", &img, &n);
    if (!rc) rc = sv_codec_predict(img, n, "a frame", m, ref, &cur, &pred, &pn);
    if (!rc && pred) rc = sv_sirs_store_frame(pred, pn, ps, psn);
    if (!rc && *ps && *psn > SV_SIRS_MAX_FRAME_BYTES)
        rc = sv_fail("frame %u: %zu bytes, over a frame's limit", h->frames[i].number, *psn);
    if (rc) free(*ps), *ps = NULL, *psn = 0;
    free(img), free(pred);
    sv_latent_frame_free(prev);
    *prev = cur;
    return rc;
}

/* Writes frame i to dst as code_frame makes it; sets its length and kind in h. */
static int write_frame(FILE *dst, const char *dst_name, sv_sirs *h, uint32_t i, const uint8_t *stored, size_t sn,
                       const sv_snc_model *m, uint32_t key_interval, sv_latent_frame *prev)
{
    uint8_t *ps = NULL;
    size_t psn = 0;
    int rc = code_frame(h, i, stored, sn, m, key_interval, prev, &ps, &psn);
    if (!rc) {
        h->frames[i].predicted = ps != NULL;
        h->frames[i].length = (uint32_t)(ps ? psn : sn);
        if (write_all(dst, ps ? ps : stored, ps ? psn : sn)) rc = sv_fail("%s: write failed (disk full?)", dst_name);
    }
    free(ps);
    return rc;
}

int seq_compress(const char *in, const char *out, const seq_compress_opts *o)
{
    const char *cmd = "compress";
    FILE *info = stdout;
    double t0 = sv_now();
    frame_list fl;
    if (list_frames(in, &o->frames, &fl)) return cli_report(cmd);
    if (sv_output_ok(out)) {
        frame_list_free(&fl);
        return cli_report(cmd);
    }
    sv_snc_model m;
    if (sv_model_open(o->model, &m)) {
        frame_list_free(&fl);
        return cli_report(cmd);
    }
    double rate = o->rate >= 0.0 ? o->rate : sv_snc_default_rate(&m);
    if (codec_rate_check(cmd, &m, rate)) {
        sv_snc_model_free(&m);
        frame_list_free(&fl);
        return 2;
    }
    sv_backend b;
    if (sv_backend_open(o->device, &b)) {
        sv_snc_model_free(&m);
        frame_list_free(&fl);
        return cli_report(cmd);
    }
    codec_model_note(o->model);
    const uint32_t F = (uint32_t)fl.n;
    int rc = 0;
    /* pass 1: the union of the frames' boxes, one frame in memory at a time; level sets
     * that share a transform keep their voxels (as a single foreign .vdb does) unless
     * --res asks for another grid */
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    size_t in_verts = 0;
    long long in_bytes = 0;
    sv_sdf_opts so;
    sv_sdf_defaults(&so);
    frame_source fs = {&fl, &so, 0, {0}, {0}};
    double voxel = 0;
    if (!o->res && level_sets_share_grid(&fl, so.band, &fs, &voxel)) rc = -1;
    for (uint32_t i = 0; i < F && !rc && fs.own_voxels; i++) in_bytes += sv_file_size(fl.path[i]);
    for (uint32_t i = 0; i < F && !rc && !fs.own_voxels; i++) {
        sv_mesh mesh = {0};
        size_t nv;
        if (o->progress) fprintf(stderr, "\r  reading the frames' boxes: %u/%u", i + 1, F);
        if (!(rc = frame_mesh(fl.path[i], &mesh, &nv))) {
            double a[3], c[3];
            sv_mesh_bbox(&mesh, a, c);
            for (int k = 0; k < 3; k++) lo[k] = fmin(lo[k], a[k]), hi[k] = fmax(hi[k], c[k]);
            in_verts += nv;
            in_bytes += sv_file_size(fl.path[i]);
        }
        sv_mesh_free(&mesh);
    }
    if (o->progress) fputc('\n', stderr);
    sv_norm norm = sv_norm_compact(sv_norm_from_bbox(lo, hi));
    if (o->res) so.res = o->res;
    so.norm = &norm;
    so.progress = o->progress;
    double t1 = sv_now();
    if (!rc && !o->quiet && fs.own_voxels) {
        fprintf(info, "%s: %u level sets (%u..%u) on one grid K=%lld at their own voxel size %.6g (%.2f s)\n", in, F,
                fl.number[0], fl.number[F - 1], (long long)sv_foreign_res(fs.lo, fs.hi), voxel, t1 - t0);
    } else if (!rc && !o->quiet) {
        fprintf(info, "%s: %u frames (%u..%u), one grid K=%d over their union box (%.4g x %.4g x %.4g) (%.2f s)\n", in, F,
                fl.number[0], fl.number[F - 1], so.res, hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], t1 - t0);
    }
    /* pass 2: each frame coded, one at a time, after a placeholder for the head (written
     * last); with --fit-decoder into a spool file first, since the update, chosen knowing
     * the frames' bytes, goes between the head and the frames */
    sv_sirs h = {.version = SV_SIRS_VERSION};
    h.nframes = F;
    h.frames = calloc(F, sizeof *h.frames);
    size_t head = sv_sirs_head_len(F);
    uint8_t *hb = calloc(1, head);
    char tmp[PATH_CAP];
    FILE *f = NULL, *spool = NULL;
    if (!rc && (!h.frames || !hb)) rc = sv_fail("out of memory for the index of %u frames", F);
    if (!rc && !(f = sv_tmp_fopen(out, tmp, sizeof tmp))) rc = -1;
    if (!rc && write_all(f, hb, head)) rc = sv_fail("%s: write failed (disk full?)", out);
    if (!rc && o->fit_decoder && !(spool = tmpfile())) rc = sv_fail("cannot create a temporary file for the frames: %s", strerror(errno));
    sv_latent_frame prev = {0}; /* the frame before's latents, which the next may be predicted from */
    uint64_t frame_bytes = 0;
    double net_s = 0, sdf_s = 0;
    size_t peak_voxels = 0;
    for (uint32_t i = 0; i < F && !rc; i++) {
        double ta = sv_now();
        sv_sir sir = {0};
        uint8_t *buf = NULL;
        size_t n = 0;
        sv_codec_stats st;
        memset(&st, 0, sizeof st);
        rc = frame_sir(&fs, i, &sir);
        double tb = sv_now();
        if (!rc) rc = codec_encode_at_effort(NULL, &sir, &m, &b, rate, 0, o->effort, 0, 0, o->progress, o->quiet ? NULL : info, &buf, &n, &st);
        sv_sirz fh;
        if (!rc && n > SV_SIRS_MAX_FRAME_BYTES) rc = sv_fail("frame %u: %zu bytes, over a frame's limit", fl.number[i], n);
        if (!rc) rc = sv_sirz_parse(buf, n, fl.path[i], &fh);
        if (!rc && i == 0) { /* the container repeats what every frame's header says */
            memcpy(h.model_id, m.id, 32); /* whole: a frame holds its first bytes */
            h.res = fh.res, h.band = fh.band, h.scale = fh.scale;
            memcpy(h.center, fh.center, sizeof h.center);
        }
        if (!rc) rc = sv_sirs_check_frame(&h, i, &fh, out);
        uint8_t *stored = NULL; /* without what the container holds */
        size_t sn = 0;
        int pred = 0; /* predicted from the frame before */
        if (!rc) rc = sv_sirs_store_frame(buf, n, &stored, &sn);
        if (!rc) h.frames[i].number = fl.number[i], h.frames[i].length = (uint32_t)sn;
        if (!rc && spool && write_all(spool, stored, sn)) rc = sv_fail("the frames' spool: write failed (disk full?)");
        if (!rc && spool) { /* what it will cost in the file: the fit prices its update against that */
            uint8_t *ps = NULL;
            size_t psn = 0;
            rc = code_frame(&h, i, stored, sn, &m, o->key_interval, &prev, &ps, &psn);
            if (ps) sn = psn, pred = 1;
            free(ps);
        }
        if (!rc && !spool) {
            rc = write_frame(f, out, &h, i, stored, sn, &m, o->key_interval, &prev);
            sn = h.frames[i].length, pred = h.frames[i].predicted;
        }
        free(stored);
        if (!rc) {
            frame_bytes += sn;
            net_s += st.net_s, sdf_s += tb - ta;
            if (sir.n > peak_voxels) peak_voxels = sir.n;
            if (!o->quiet)
                fprintf(info, "  frame %u (%u/%u): %zu voxels -> %zu bytes%s (%.2f s)\n", fl.number[i], i + 1, F, sir.n, sn,
                        pred ? ", predicted from the frame before" : "", sv_now() - ta);
            fflush(info);
        }
        free(buf);
        sv_sir_free(&sir);
    }
    const double code_s = sv_now() - t1;
    /* --fit-decoder: the decoder tuned to these frames (their latents stay the shipped
     * encoder's), the update that saves most at equal error sent before them, or none */
    uint8_t *update = NULL;
    size_t update_n = 0;
    double fit_s = 0;
    if (!rc && o->fit_decoder) {
        double ta = sv_now();
        sv_fit_opts fo;
        sv_fit_defaults(&fo, F);
        if (o->fit_steps) fo.steps = o->fit_steps;
        fo.frame_bytes = (double)frame_bytes;
        fit_progress fp = {0};
        if (o->progress) fo.progress = show_fit, fo.user = &fp;
        sv_fit_stats fst;
        fit_check fc = {&fl, &h, spool, o->model, &b.be, calloc(F, sizeof(sv_mesh)), calloc(F, sizeof(sv_eval_ref *))};
        fo.check_error = fit_check_error, fo.check_user = &fc;
        rc = fc.meshes && fc.refs ? sv_backend_add_backward(&b) : sv_fail("out of memory");
        if (!rc) rc = sv_fit_decoder(&m, &b.be, rate, F, frame_sir, &fs, &fo, &update, &update_n, &fst);
        fit_check_free(&fc, F);
        if (!rc && update_n > SV_SIRS_MAX_UPDATE_BYTES) rc = sv_fail("the decoder update is %zu bytes, over the format's limit", update_n);
        if (!rc && update_n) { /* the decoder must take it back */
            sv_snc_model fitted;
            if (!(rc = sv_model_open(o->model, &fitted))) rc = sv_update_apply(update, update_n, "the fitted decoder", &fitted);
            sv_snc_model_free(&fitted);
        }
        fit_s = sv_now() - ta;
        if (!rc && !o->quiet) {
            fprintf(info, "  decoder fitted: %d steps, loss %.5f -> %.5f; on %d check frames surface Chamfer-L1 %.6g -> %.6g",
                    fo.steps, fst.loss_first, fst.loss_last, fo.check_frames < (int)F ? fo.check_frames : (int)F,
                    fst.loss_shipped, fst.loss_sent);
            if (update_n)
                fprintf(info, "; update %zu bytes (changes of %d+ steps: %zu of %zu weights and biases)", update_n,
                        fst.threshold, fst.changed_weights + fst.changed_biases, fst.values);
            else
                fprintf(info, "; no update pays for its bytes: the shipped decoder it is");
            fprintf(info, " (%.1f s)\n", fit_s);
        }
        h.update_len = (uint32_t)update_n;
        if (!rc && write_all(f, update, update_n)) rc = sv_fail("%s: write failed (disk full?)", out);
        /* the spooled frames after the update, predicted from one another as they go */
        sv_latent_frame_free(&prev);
        if (!rc && fseeko(spool, 0, SEEK_SET) != 0) rc = sv_fail("the frames' spool: %s", strerror(errno));
        frame_bytes = 0;
        for (uint32_t i = 0; i < F && !rc; i++) {
            size_t sn = h.frames[i].length;
            uint8_t *stored = malloc(sn ? sn : 1);
            if (!stored) rc = sv_fail("out of memory");
            else if (fread(stored, 1, sn, spool) != sn) rc = sv_fail("the frames' spool: read error");
            if (!rc) rc = write_frame(f, out, &h, i, stored, sn, &m, o->key_interval, &prev);
            if (!rc) frame_bytes += h.frames[i].length;
            free(stored);
        }
    }
    sv_latent_frame_free(&prev);
    if (spool) fclose(spool);
    uint64_t total = head + update_n + frame_bytes;
    if (!rc && sv_sirs_pack_head(&h, hb)) rc = -1;
    if (!rc && (fseeko(f, 0, SEEK_SET) != 0 || write_all(f, hb, head))) rc = sv_fail("%s: write failed", out);
    if (f) {
        int bad = ferror(f);
        if (fclose(f) != 0 || bad) rc = rc ? rc : sv_fail("%s: write failed (disk full?)", out);
        if (rc) remove(tmp);
        else rc = sv_commit_tmp(tmp, out);
    }
    if (!rc && !o->quiet) {
        uint32_t npred = 0;
        for (uint32_t i = 0; i < F; i++) npred += h.frames[i].predicted;
        fprintf(info, "%s -> %s: %u frames, %llu bytes (%.0f per frame, %u predicted from the frame before; header and "
                      "index %zu bytes",
                in, out, F, (unsigned long long)total, (double)(total - head - update_n) / F, npred, head);
        if (update_n) fprintf(info, ", decoder update %zu bytes", update_n);
        fprintf(info, "; input %lld bytes, %.1fx smaller)", in_bytes, (double)in_bytes / (double)total);
        if (in_verts) fprintf(info, ", %.2f bits per input vertex", 8.0 * (double)total / (double)in_verts);
        fprintf(info, "\n  time: %.2f s per frame (SDF %.2f s, encoder %.2f s, %s)", code_s / F, sdf_s / F, net_s / F,
                b.name);
        if (o->fit_decoder) fprintf(info, ", decoder fitting %.1f s", fit_s);
        fprintf(info, ", total %.2f s; largest frame %zu voxels\n", sv_now() - t0, peak_voxels);
    }
    free(update);
    free(hb);
    sv_sirs_free(&h);
    frame_list_free(&fl);
    sv_backend_close(&b);
    sv_snc_model_free(&m);
    return rc ? cli_report(cmd) : 0;
}

/* ---- decompress ---- */

int seq_decompress(const char *in, const char *out, const seq_decompress_opts *o)
{
    const char *cmd = "decompress";
    double t0 = sv_now();
    size_t at, len;
    int w, z;
    const int field = pattern_field(out, &at, &len, &w, &z);
    if (field < 0) return cli_usage_error(cmd, "'%s': a frame pattern takes one %%d, %%04d or #### field", out);
    if (!sv_path_has_ext(out, ".vdb") && !sv_mesh_writable_ext(out))
        return cli_usage_error(cmd, "the output must be a .vdb, .obj, .ply or .stl pattern, got '%s'", out);
    sv_sirs h;
    FILE *f;
    if (sv_sirs_open(in, &h, &f)) return cli_report(cmd);
    /* the frames asked for: a range of numbers (random access), or all */
    uint32_t first = 0, last = h.nframes - 1;
    int rc = 0;
    if (o->frames.given) {
        first = h.nframes, last = 0;
        for (uint32_t i = 0; i < h.nframes; i++)
            if (h.frames[i].number >= o->frames.lo && h.frames[i].number <= o->frames.hi) {
                if (first == h.nframes) first = i;
                last = i;
            }
        if (first == h.nframes)
            rc = sv_fail("%s: no frame in %u-%u (its frames are %u..%u)", in, o->frames.lo, o->frames.hi,
                         h.frames[0].number, h.frames[h.nframes - 1].number);
    }
    if (!rc && field == 0 && last != first) {
        fclose(f);
        sv_sirs_free(&h);
        return cli_usage_error(cmd, "'%s' names one file for %u frames: give a pattern (out.%%04d.ply, out.####.vdb) "
                                    "or --frame I", out, last - first + 1);
    }
    sv_snc_model m;
    sv_backend b;
    int have_m = 0, have_b = 0;
    if (!rc && !(rc = sv_model_open_for(o->model, h.model_id, 32, &m))) have_m = 1;
    if (!rc && h.update_len) { /* the decoder fitted to this sequence */
        uint8_t *u;
        size_t un;
        if (!(rc = sv_sirs_read_update(f, &h, in, &u, &un))) rc = sv_update_apply(u, un, in, &m);
        free(u);
    }
    if (!rc && !(rc = sv_backend_open(o->device, &b))) have_b = 1;
    if (!rc) codec_model_note(o->model);
    double t1 = sv_now(), dec_s = 0;
    /* a predicted frame needs the latents of the frames before it back to one coded alone:
     * entropy decoding only, no network */
    sv_latent_frame prev = {0};
    uint32_t start = first, walked = 0;
    while (!rc && start > 0 && h.frames[start].predicted) start--;
    for (uint32_t i = start; i < first && !rc; i++, walked++) {
        uint8_t *buf = NULL;
        size_t n = 0;
        sv_sirz fh;
        sv_sparse y;
        size_t counts[SV_SIRZ_MAX_STAGES];
        sv_latent_frame cur;
        char what[PATH_CAP + 32];
        snprintf(what, sizeof what, "%s (frame %u)", in, h.frames[i].number);
        if (!(rc = sv_sirs_read_frame(f, &h, i, in, &buf, &n))) rc = sv_codec_check_memory(buf, n, what, o->max_memory);
        if (!rc)
            rc = sv_codec_decode_latents_ref(buf, n, what, &m, sv_sirs_reference(&h, i, &prev), &cur, &fh, &y,
                                             counts, NULL);
        free(buf);
        if (!rc) sv_sparse_free(&y), sv_latent_frame_free(&prev), prev = cur;
    }
    double walk_s = sv_now() - t1;
    for (uint32_t i = first; i <= last && !rc; i++) {
        double ta = sv_now();
        char path[PATH_CAP], what[PATH_CAP + 32];
        if (field) rc = pattern_format(out, h.frames[i].number, path, sizeof path);
        else snprintf(path, sizeof path, "%s", out);
        snprintf(what, sizeof what, "%s (frame %u)", in, h.frames[i].number);
        if (!rc) rc = sv_output_ok(path);
        uint8_t *buf = NULL;
        size_t n = 0;
        if (!rc) rc = sv_sirs_read_frame(f, &h, i, in, &buf, &n);
        sv_sir sir = {0};
        sv_codec_stats st;
        memset(&st, 0, sizeof st);
        sv_latent_frame cur = {0};
        if (!rc)
            rc = sv_codec_decode_ref(buf, n, what, &m, &b.be, o->max_memory, sv_sirs_reference(&h, i, &prev),
                                     i < last ? &cur : NULL, &sir, &st, NULL);
        free(buf);
        sv_latent_frame_free(&prev);
        prev = cur;
        if (!rc && sir.n == 0) rc = sv_fail("%s: decoded no voxel inside the grid", what);
        double tb = sv_now();
        size_t faces = 0;
        if (!rc) rc = sv_sir_write(path, &sir, &o->vo, &faces);
        if (!rc && !o->quiet) {
            printf("  frame %u -> %s: %zu bytes%s -> %zu voxels", h.frames[i].number, path, n,
                   h.frames[i].predicted ? " (predicted)" : "", sir.n);
            if (faces) printf(", %zu faces", faces);
            printf(" (decode %.2f s, write %.2f s)\n", tb - ta, sv_now() - tb);
            fflush(stdout);
        }
        dec_s += tb - ta;
        sv_sir_free(&sir);
    }
    sv_latent_frame_free(&prev);
    if (!rc && !o->quiet && walked)
        printf("%s: %u frame%s before frame %u entropy-decoded for its reference (%.3f s)\n", in, walked,
               walked == 1 ? "" : "s", h.frames[first].number, walk_s);
    if (!rc && !o->quiet)
        printf("%s: %u of %u frames decoded, K=%d (%s); time: model and device %.2f s, %.2f s per frame to decode, total %.2f s\n",
               in, last - first + 1, h.nframes, h.res, b.name, t1 - t0, dec_s / (last - first + 1), sv_now() - t0);
    fclose(f);
    if (have_b) sv_backend_close(&b);
    if (have_m) sv_snc_model_free(&m);
    sv_sirs_free(&h);
    return rc ? cli_report(cmd) : 0;
}

/* ---- info ---- */

int seq_info(const char *path)
{
    sv_sirs h;
    FILE *f;
    if (sv_sirs_open(path, &h, &f)) return -1;
    int rc = 0;
    uint64_t lo = UINT64_MAX, hi = 0, sum = 0;
    for (uint32_t i = 0; i < h.nframes; i++) { /* every frame's header, not just the index */
        uint8_t *buf;
        size_t n;
        if ((rc = sv_sirs_read_frame(f, &h, i, path, &buf, &n))) break;
        free(buf);
        n = h.frames[i].length; /* as stored (version 2: without the container's fields) */
        lo = n < lo ? n : lo, hi = n > hi ? n : hi, sum += n;
    }
    fclose(f);
    if (!rc) {
        char hex[65];
        for (int k = 0; k < 32; k++) snprintf(hex + 2 * k, 3, "%02x", h.model_id[k]);
        printf("%s: sirvdb sequence, %u frames (%u..%u), %llu bytes (CRCs ok)\n", path, h.nframes, h.frames[0].number,
               h.frames[h.nframes - 1].number, (unsigned long long)(sum + h.update_len + sv_sirs_head_len(h.nframes)));
        printf("  %-20s %u\n", "format version", h.version);
        printf("  %-20s %s\n", "model id", hex);
        printf("  %-20s K=%d, band %g (every frame)\n", "grid", h.res, h.band);
        printf("  %-20s center (%.9g, %.9g, %.9g), scale %.9g\n", "normalisation", h.center[0], h.center[1],
               h.center[2], h.scale);
        printf("  %-20s %zu bytes\n", "header and index", sv_sirs_head_len(h.nframes));
        if (h.update_len) printf("  %-20s %u bytes (the decoder fitted to the sequence)\n", "decoder update", h.update_len);
        uint32_t npred = 0;
        for (uint32_t i = 0; i < h.nframes; i++) npred += h.frames[i].predicted;
        printf("  %-20s %.0f bytes mean, %llu..%llu; %u predicted from the frame before\n", "frames",
               (double)sum / h.nframes, (unsigned long long)lo, (unsigned long long)hi, npred);
    }
    sv_sirs_free(&h);
    return rc;
}
