#include "mesh_sniff.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"
#include "path_util.h"

/* Next line of head at *pos (without the newline) into line; 0 at the end. */
static int next_line(const unsigned char *head, size_t n, size_t *pos, char *line, size_t cap)
{
    if (*pos >= n) return 0;
    size_t k = 0;
    while (*pos < n && head[*pos] != '\n') {
        if (k + 1 < cap) line[k++] = (char)head[*pos];
        (*pos)++;
    }
    if (*pos < n) (*pos)++;
    while (k && line[k - 1] == '\r') k--;
    line[k] = 0;
    return 1;
}

static int sniff_ply(const char *path, const unsigned char *head, size_t n, long long size)
{
    size_t pos = 0;
    char line[256];
    if (n < 4 || memcmp(head, "ply", 3) != 0) return sv_fail("%s: not a PLY file (no 'ply' magic)", path);
    int binary = 0, in_vertex = 0, done = 0;
    unsigned long long nv = 0, nf = 0, vbytes = 0;
    while (next_line(head, n, &pos, line, sizeof line)) {
        if (strncmp(line, "format ", 7) == 0) binary = strstr(line, "binary") != NULL;
        else if (strncmp(line, "element ", 8) == 0) {
            char *end;
            const char *cnt = strrchr(line, ' ') + 1;
            unsigned long long c = strtoull(cnt, &end, 10);
            if (end == cnt || *end) return sv_fail("%s: bad PLY element line '%s'", path, line);
            in_vertex = strncmp(line + 8, "vertex ", 7) == 0;
            if (in_vertex) nv = c;
            else if (strncmp(line + 8, "face ", 5) == 0) nf = c;
        } else if (strncmp(line, "property ", 9) == 0 && in_vertex) {
            vbytes += strstr(line, "double") || strstr(line, "float64") || strstr(line, "int64") ? 8 : 4;
        } else if (strcmp(line, "end_header") == 0) {
            done = 1;
            break;
        }
    }
    if (!done) return sv_fail("%s: PLY header has no end_header (truncated file?)", path);
    unsigned long long body = (unsigned long long)size - pos;
    /* binary: a vertex takes its properties' bytes (at least 1 each), a face at least 1
     * byte; ascii: every value takes at least two characters */
    unsigned long long need = binary ? nv * (vbytes ? vbytes / 4 : 1) + nf : 2 * (nv + nf);
    if (nv > body || nf > body || need > body)
        return sv_fail("%s: PLY header claims %llu vertices and %llu faces, more than the file holds", path, nv, nf);
    return 0;
}

/* 1 if tok is an OFF magic OpenMesh reads: [ST][C][N][4]OFF (no dimension-prefixed nOFF). */
static int off_magic(const char *tok, size_t len)
{
    static const char *const pre[] = {"ST", "C", "N", "4"};
    size_t at = 0;
    for (int k = 0; k < 4; k++) {
        size_t l = strlen(pre[k]);
        if (len - at > 3 && !strncmp(tok + at, pre[k], l)) at += l;
    }
    return len - at == 3 && !strncmp(tok + at, "OFF", 3);
}

/* The next whitespace-separated token of the header lines (comments skipped): its bounds
 * in line, reading further lines of head as needed. 0 when there is none. */
static int off_token(const unsigned char *head, size_t n, size_t *pos, char *line, size_t cap, char **p, char **tok,
                     size_t *len)
{
    for (;;) {
        while (**p == ' ' || **p == '\t' || **p == '\r') (*p)++;
        if (**p && **p != '#') break;
        if (!next_line(head, n, pos, line, cap)) return 0;
        *p = line;
    }
    *tok = *p;
    while (**p && **p != ' ' && **p != '\t' && **p != '\r' && **p != '#') (*p)++;
    *len = (size_t)(*p - *tok);
    return 1;
}

/* The header as OpenMesh reads it: a magic token, then the vertex, face (and edge) counts as
 * whole integer tokens, on any lines. A file it would misread (and trust) is refused. */
static int sniff_off(const char *path, const unsigned char *head, size_t n, long long size)
{
    size_t pos = 0, len;
    char line[256], *p = line, *tok;
    line[0] = 0;
    if (!off_token(head, n, &pos, line, sizeof line, &p, &tok, &len))
        return sv_fail("%s: OFF header without vertex and face counts", path);
    if (!off_magic(tok, len)) return sv_fail("%s: bad OFF header: '%.*s' is not an OFF magic", path, (int)len, tok);
    {
        char *q = p; /* OpenMesh reads the counts from the next line: nothing else may follow */
        while (*q == ' ' || *q == '\t' || *q == '\r') q++;
        if (*q && *q != '#' && !(len == 3 && !strncmp(q, "BINARY", 6)))
            return sv_fail("%s: bad OFF header: the counts must be on the line after %.*s", path, (int)len, tok);
    }
    unsigned long long count[2];
    for (int k = 0; k < 2; k++) {
        if (!off_token(head, n, &pos, line, sizeof line, &p, &tok, &len))
            return sv_fail("%s: OFF header without vertex and face counts", path);
        if (k == 0 && len == 6 && !strncmp(tok, "BINARY", 6)) return 0; /* binary counts follow; OpenMesh checks them */
        char *end;
        count[k] = strtoull(tok, &end, 10);
        if (end != tok + len || !(tok[0] >= '0' && tok[0] <= '9'))
            return sv_fail("%s: bad OFF header: count '%.*s' is not a whole number", path, (int)len, tok);
    }
    /* every vertex needs at least 6 characters ("0 0 0\n"), every face 8 */
    if (count[0] > (unsigned long long)size / 6 || count[1] > (unsigned long long)size / 8)
        return sv_fail("%s: OFF header claims %llu vertices and %llu faces, more than the file holds", path, count[0],
                       count[1]);
    return 0;
}

static int sniff_stl(const char *path, const unsigned char *head, size_t n, long long size)
{
    if (n >= 5 && memcmp(head, "solid", 5) == 0 && memchr(head, '\n', n) && size > 84) {
        /* ASCII, unless the binary size rule holds (binary files may start with "solid") */
        if (n < 84) return 0;
        uint32_t c = head[80] | head[81] << 8 | head[82] << 16 | (uint32_t)head[83] << 24;
        if (84 + 50ull * c != (unsigned long long)size) return 0;
    }
    if (size < 84) return sv_fail("%s: too short for a binary STL file", path);
    uint32_t c = head[80] | head[81] << 8 | head[82] << 16 | (uint32_t)head[83] << 24;
    if (84 + 50ull * c > (unsigned long long)size)
        return sv_fail("%s: binary STL claims %u triangles, more than the file holds", path, c);
    return 0;
}

int sv_mesh_sniff(const char *path, const unsigned char *head, size_t n, long long size)
{
    if (sv_path_has_ext(path, ".ply")) return sniff_ply(path, head, n, size);
    if (sv_path_has_ext(path, ".off")) return sniff_off(path, head, n, size);
    if (sv_path_has_ext(path, ".stl")) return sniff_stl(path, head, n, size);
    return 0; /* OBJ is read line by line; nothing to trust up front */
}

/* ---- OBJ: what OpenMesh drops without a word ---- */

/* The next whitespace-separated token of [*p, end) on this line: its bounds, or 0 at the
 * line's end. */
static int obj_token(const unsigned char **p, const unsigned char *end, const unsigned char **tb, size_t *tl)
{
    const unsigned char *q = *p;
    while (q < end && (*q == ' ' || *q == '\t' || *q == '\r')) q++;
    if (q >= end || *q == '\n' || *q == '#') {
        *p = q;
        return 0;
    }
    *tb = q;
    while (q < end && *q != ' ' && *q != '\t' && *q != '\r' && *q != '\n') q++;
    *tl = (size_t)(q - *tb);
    *p = q;
    return 1;
}

int sv_obj_check(const char *path, const unsigned char *buf, size_t n)
{
    const unsigned char *p = buf, *end = buf + n;
    long long nv = 0, line = 0;
    while (p < end) {
        line++;
        const unsigned char *tb;
        size_t tl;
        char tok[64];
        if (obj_token(&p, end, &tb, &tl)) {
            int is_v = tl == 1 && tb[0] == 'v', is_f = tl == 1 && tb[0] == 'f';
            if (is_v) nv++;
            for (int k = 0; (is_v || is_f) && obj_token(&p, end, &tb, &tl); k++) {
                size_t l = tl < sizeof tok - 1 ? tl : sizeof tok - 1;
                memcpy(tok, tb, l);
                tok[l] = 0;
                if (is_v && k < 3) {
                    char *e;
                    double x = strtod(tok, &e);
                    if (e == tok || !isfinite(x))
                        return sv_fail("%s: line %lld: vertex coordinate '%s' is not a finite number", path, line, tok);
                } else if (is_f) {
                    char *e;
                    errno = 0;
                    long long i = strtoll(tok, &e, 10);
                    if (e == tok || (*e && *e != '/') || errno == ERANGE || i == 0 || i > nv || i < -nv)
                        return sv_fail("%s: line %lld: face index '%s' names no vertex (%lld defined so far)", path,
                                       line, tok, nv);
                }
            }
        }
        while (p < end && *p != '\n') p++; /* the rest of the line (comments, extra values) */
        if (p < end) p++;
    }
    return 0;
}

/* ---- OFF: what OpenMesh trusts ---- */

int sv_off_check(const char *path, const unsigned char *buf, size_t n)
{
    const unsigned char *p = buf, *end = buf + n;
    long long line = 0, nv = -1, nf = -1, ne = -1, seen_v = 0, seen_f = 0;
    int magic = 0;
    char tok[64];
    while (p < end) {
        line++;
        const unsigned char *tb;
        size_t tl;
        int k = 0;
        long long valence = -1, idx_seen = 0;
        while (obj_token(&p, end, &tb, &tl)) {
            size_t l = tl < sizeof tok - 1 ? tl : sizeof tok - 1;
            memcpy(tok, tb, l);
            tok[l] = 0;
            char *e;
            if (!magic) {
                if (strcmp(tok, "OFF"))
                    return sv_fail("%s: line %lld: '%s': only plain OFF is read (no colour, normal or texture "
                                   "variants)", path, line, tok);
                magic = 1;
                /* OpenMesh reads the counts from the next line and would ignore these */
                if (obj_token(&p, end, &tb, &tl))
                    return sv_fail("%s: line %lld: the counts must be on the line after OFF", path, line);
                continue;
            }
            if (ne < 0) { /* the counts: vertices, faces, edges */
                if (nv < 0 && !strcmp(tok, "BINARY")) return 0; /* binary OFF: OpenMesh checks its counts */
                long long v = strtoll(tok, &e, 10);
                if (*e || v < 0) return sv_fail("%s: line %lld: bad OFF count '%s'", path, line, tok);
                if (nv < 0) nv = v;
                else if (nf < 0) nf = v;
                else ne = v;
                continue;
            }
            if (k == 0 && seen_v == nv && seen_f == nf) break; /* edges count and trailing text */
            if (seen_v < nv) { /* a vertex line: three finite coordinates */
                double x = strtod(tok, &e);
                if (k < 3 && (e == tok || !isfinite(x)))
                    return sv_fail("%s: line %lld: vertex coordinate '%s' is not a finite number", path, line, tok);
            } else if (seen_f < nf) {
                long long v = strtoll(tok, &e, 10);
                if (k == 0) {
                    if (*e || v < 1 || v > 1000000)
                        return sv_fail("%s: line %lld: a face of '%s' vertices", path, line, tok);
                    valence = v;
                } else if (idx_seen < valence) {
                    if (*e || v < 0 || v >= nv)
                        return sv_fail("%s: line %lld: face index '%s' names no vertex (%lld vertices)", path, line, tok, nv);
                    idx_seen++;
                }
            }
            k++;
        }
        if (k > 0 && ne >= 0) {
            if (seen_v < nv) {
                if (k < 3) return sv_fail("%s: line %lld: a vertex needs three coordinates", path, line);
                seen_v++;
            } else if (seen_f < nf) {
                if (idx_seen < valence)
                    return sv_fail("%s: line %lld: a face of %lld vertices lists %lld", path, line, valence, idx_seen);
                seen_f++;
            }
        }
        while (p < end && *p != '\n') p++;
        if (p < end) p++;
    }
    if (!magic || ne < 0) return sv_fail("%s: OFF header without vertex, face and edge counts", path);
    if (seen_v < nv || seen_f < nf)
        return sv_fail("%s: OFF claims %lld vertices and %lld faces, the file holds %lld and %lld (truncated?)", path,
                       nv, nf, seen_v, seen_f);
    return 0;
}
