/* Our readers of the text mesh formats (text_read.h says why OpenMesh's are not used).
 * Both are line formats. OFF: a vertex line is three coordinates, then optional normal,
 * colour or texture values; a face line is its corner count, that many vertex indices,
 * then optional colour values. OBJ: "v x y z ..." and "f i[/t][/n] ..." lines, indices
 * from 1 (negative ones count back from the last vertex); all other lines are skipped. */
#include "text_read.h"

#include <errno.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"

#define MAX_CORNERS 256 /* corners of one face, as for PLY */

typedef struct {
    const char *path;
    const unsigned char *p, *end;
    long long line; /* of the token last read, from 1 */
    char tok[64];
} text;

/* A line ends at LF, CR LF or a lone CR (old Mac files). */
static int line_end(unsigned char c) { return c == '\n' || c == '\r'; }

/* The next whitespace-separated token of [*p, end) on the current line: its bounds in *tb
 * and *tl, *p moved past it; 0 (*p left at the line's end or comment) at the line's end. */
static int line_token(const unsigned char **p, const unsigned char *end, const unsigned char **tb, size_t *tl)
{
    const unsigned char *q = *p;
    while (q < end && (*q == ' ' || *q == '\t')) q++;
    if (q >= end || line_end(*q) || *q == '#') {
        *p = q;
        return 0;
    }
    *tb = q;
    while (q < end && *q != ' ' && *q != '\t' && !line_end(*q)) q++;
    *tl = (size_t)(q - *tb);
    *p = q;
    return 1;
}

/* Moves *p past the end of its line (LF, CR LF or CR). */
static void skip_line(const unsigned char **p, const unsigned char *end)
{
    while (*p < end && !line_end(**p)) (*p)++;
    if (*p < end) {
        unsigned char c = *(*p)++;
        if (c == '\r' && *p < end && **p == '\n') (*p)++;
    }
}

/* Moves to the next line that holds a token (comments and blank lines skipped); 0 at the
 * end of the file. */
static int next_content_line(text *t)
{
    while (t->p < t->end) {
        const unsigned char *q = t->p, *tb;
        size_t tl;
        if (line_token(&q, t->end, &tb, &tl)) return 1;
        skip_line(&t->p, t->end);
        t->line++;
    }
    return 0;
}

/* The next token of the current line into t->tok; 0 at the line's end, -1 (error
 * recorded) if it is too long to be a number or holds a NUL byte (which would end it
 * early for strtod). */
static int token(text *t)
{
    const unsigned char *tb;
    size_t tl;
    if (!line_token(&t->p, t->end, &tb, &tl)) return 0;
    if (tl >= sizeof t->tok) return sv_fail("%s: line %lld: value '%.20s...' is too long", t->path, t->line, tb);
    if (memchr(tb, 0, tl)) return sv_fail("%s: line %lld: a NUL byte in a value (a binary file?)", t->path, t->line);
    memcpy(t->tok, tb, tl);
    t->tok[tl] = 0;
    return 1;
}

/* Skips what is left of the current line (values the mesh does not keep). */
static void end_line(text *t)
{
    skip_line(&t->p, t->end);
    t->line++;
}

/* The current token as a whole number in [0, max]: the number, -1 (error recorded naming
 * what) if it is not a whole number, -2 (nothing recorded) if it is one beyond max. */
static long long whole(text *t, long long max, const char *what)
{
    char *e;
    errno = 0;
    long long v = strtoll(t->tok, &e, 10);
    if (e == t->tok || *e || errno == ERANGE || v < 0)
        return sv_fail("%s: line %lld: %s '%s' is not a whole number", t->path, t->line, what, t->tok);
    return v > max ? -2 : v;
}

/* The current token as a coordinate into *x; -1 (error recorded) if it is not a number
 * a float holds. */
static int coordinate(text *t, float *x)
{
    char *e;
    double v = strtod(t->tok, &e);
    if (e == t->tok || *e || !(fabs(v) < 0x1.ffffffp+127)) /* what rounds to at most FLT_MAX */
        return sv_fail("%s: line %lld: vertex coordinate '%s' is not a finite number", t->path, t->line, t->tok);
    *x = (float)v;
    return 0;
}

/* The next three tokens of the line as a vertex's coordinates into xyz; -1 (error
 * recorded) if there are fewer or one is not a number a float holds. */
static int vertex_coordinates(text *t, float xyz[3])
{
    for (int k = 0; k < 3; k++) {
        int r = token(t);
        if (r < 0) return -1;
        if (r == 0) return sv_fail("%s: line %lld: a vertex needs three coordinates", t->path, t->line);
        if (coordinate(t, &xyz[k])) return -1;
    }
    return 0;
}

/* The length of the magic tok starts with, [ST][C][N]OFF, or 0 if none; 4OFF (4D) and
 * nOFF (any dimension) are refused. */
static size_t off_magic(const char *tok)
{
    static const char *const pre[] = {"ST", "C", "N"};
    size_t len = strlen(tok), at = 0;
    for (int k = 0; k < 3; k++) {
        size_t l = strlen(pre[k]);
        if (len - at > 3 && !strncmp(tok + at, pre[k], l)) at += l;
    }
    return len - at >= 3 && !strncmp(tok + at, "OFF", 3) ? at + 3 : 0;
}

/* buf past a UTF-8 byte-order mark, if it starts with one (some Windows exporters write it). */
static const unsigned char *skip_bom(const unsigned char *buf, size_t n)
{
    return n >= 3 && buf[0] == 0xEF && buf[1] == 0xBB && buf[2] == 0xBF ? buf + 3 : buf;
}

static int parse_off(text *t, sv_mesh *m)
{
    int r;
    if (!next_content_line(t)) return sv_fail("%s: not an OFF file (empty)", t->path);
    if ((r = token(t)) < 0) return -1;
    size_t magic = off_magic(t->tok), glued = strlen(t->tok) - magic;
    if (!magic || strspn(t->tok + magic, "0123456789") != glued)
        return sv_fail("%s: line %lld: '%s' is not an OFF magic", t->path, t->line, t->tok);
    /* the counts: on the magic's line (ModelNet40 glues the first to it: "OFF490 518 0")
     * or on the next line that holds any */
    if (glued) {
        memmove(t->tok, t->tok + magic, glued + 1);
        r = 1;
    } else if ((r = token(t)) < 0) return -1;
    if (r == 1 && !strcmp(t->tok, "BINARY"))
        return sv_fail("%s: binary OFF is not read (convert it to ASCII OFF or PLY)", t->path);
    if (r == 0) {
        end_line(t);
        if (!next_content_line(t)) return sv_fail("%s: OFF header without vertex and face counts", t->path);
        if (token(t) < 0) return -1;
    }
    long long count[2];
    for (int k = 0; k < 2; k++) {
        if (k && (r = token(t)) != 1)
            return r < 0 ? -1 : sv_fail("%s: line %lld: OFF header without a face count", t->path, t->line);
        if ((count[k] = whole(t, LLONG_MAX, "count")) < 0) return -1;
    }
    end_line(t); /* the edge count, which nothing needs */
    size_t n = (size_t)(t->end - t->p);
    /* a vertex line takes at least 5 characters ("0 0 0", the last without a newline), a
     * face line 1 and its newline ("0\n") */
    if (count[0] > (long long)(n / 5) || count[1] > (long long)(n / 2 + 1) || count[0] > UINT32_MAX)
        return sv_fail("%s: OFF header claims %lld vertices and %lld faces, more than the file holds", t->path,
                       count[0], count[1]);
    size_t nv = (size_t)count[0], nf = (size_t)count[1], cap = nf ? nf : 1;
    if (sv_mesh_alloc(m, nv, cap)) return -1;
    m->nfaces = 0;
    for (size_t v = 0; v < nv; v++) {
        if (!next_content_line(t)) goto truncated;
        if (vertex_coordinates(t, m->verts + 3 * v)) return -1;
        end_line(t);
    }
    for (size_t f = 0; f < nf; f++) {
        if (!next_content_line(t)) goto truncated;
        if (token(t) < 0) return -1;
        long long corners = whole(t, MAX_CORNERS, "corner count");
        if (corners == -2)
            return sv_fail("%s: line %lld: a face of %s corners (at most %d are read)", t->path, t->line, t->tok,
                           MAX_CORNERS);
        if (corners < 0) return -1;
        uint32_t idx[MAX_CORNERS];
        for (long long q = 0; q < corners; q++) {
            r = token(t);
            if (r < 0) return -1;
            if (r == 0)
                return sv_fail("%s: line %lld: a face of %lld corners lists %lld", t->path, t->line, corners, q);
            long long i = whole(t, (long long)nv - 1, "vertex index");
            if (i == -2)
                return sv_fail("%s: line %lld: vertex index %s names no vertex (%zu vertices)", t->path, t->line,
                               t->tok, nv);
            if (i < 0) return -1;
            idx[q] = (uint32_t)i;
        }
        end_line(t); /* a face colour, if any */
        for (long long q = 2; q < corners; q++) { /* polygons become fans of triangles */
            if (m->nfaces == cap) {
                uint32_t *g = realloc(m->faces, 2 * cap * 3 * sizeof *g);
                if (!g) return sv_fail("out of memory reading %s", t->path);
                m->faces = g;
                cap *= 2;
            }
            uint32_t *tri = m->faces + 3 * m->nfaces++;
            tri[0] = idx[0], tri[1] = idx[q - 1], tri[2] = idx[q];
        }
    }
    return 0;
truncated:
    return sv_fail("%s: OFF claims %zu vertices and %zu faces but ends early (truncated file?)", t->path, nv, nf);
}

int sv_off_parse(const char *path, const unsigned char *buf, size_t n, sv_mesh *m)
{
    memset(m, 0, sizeof *m);
    text t = {path, skip_bom(buf, n), buf + n, 1, {0}};
    if (parse_off(&t, m) == 0) return 0;
    sv_mesh_free(m);
    return -1;
}

/* One pass over an OBJ file: counts the vertices and triangles (m->verts NULL) or stores
 * them (arrays allocated by the counting pass). */
static int obj_pass(text *t, sv_mesh *m)
{
    size_t nv = 0, nt = 0;
    for (; next_content_line(t); end_line(t)) {
        if (token(t) < 0) return -1;
        int is_v = !strcmp(t->tok, "v"), is_f = !strcmp(t->tok, "f");
        if (is_v) {
            float xyz[3];
            if (vertex_coordinates(t, xyz)) return -1;
            if (m->verts) memcpy(m->verts + 3 * nv, xyz, sizeof xyz);
            if (++nv > UINT32_MAX) return sv_fail("%s: too many vertices", t->path);
        } else if (is_f) { /* a fan of triangles from the first corner */
            uint32_t first = 0, prev = 0;
            int r;
            for (long long q = 0; (r = token(t)) == 1; q++) {
                char *e;
                errno = 0;
                long long i = strtoll(t->tok, &e, 10); /* the vertex index, before any '/' */
                if (e == t->tok || (*e && *e != '/') || errno == ERANGE || i == 0 || i > (long long)nv ||
                    i < -(long long)nv)
                    return sv_fail("%s: line %lld: face index '%s' names no vertex (%zu defined so far)", t->path,
                                   t->line, t->tok, nv);
                uint32_t v = (uint32_t)(i > 0 ? i - 1 : (long long)nv + i);
                if (q == 0) first = v;
                else if (q >= 2) {
                    if (m->verts) {
                        uint32_t *tri = m->faces + 3 * nt;
                        tri[0] = first, tri[1] = prev, tri[2] = v;
                    }
                    nt++;
                }
                prev = v;
            }
            if (r < 0) return -1;
        }
    }
    if (!m->verts) return sv_mesh_alloc(m, nv, nt);
    return 0;
}

int sv_obj_parse(const char *path, const unsigned char *buf, size_t n, sv_mesh *m)
{
    memset(m, 0, sizeof *m);
    for (int pass = 0; pass < 2; pass++) {
        text t = {path, skip_bom(buf, n), buf + n, 1, {0}};
        if (obj_pass(&t, m)) {
            sv_mesh_free(m);
            return -1;
        }
    }
    return 0;
}

int sv_stl_ascii_check(const char *path, const unsigned char *buf, size_t n)
{
    text t = {path, buf, buf + n, 1, {0}};
    for (; next_content_line(&t); end_line(&t)) {
        if (token(&t) < 0) return -1;
        float xyz[3];
        if (!strcmp(t.tok, "vertex") && vertex_coordinates(&t, xyz)) return -1;
    }
    return 0;
}
