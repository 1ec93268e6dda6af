#include "ply_read.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "error.h"

enum { T_NONE, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_F32, T_F64 };
enum { F_ASCII, F_LE, F_BE };

#define MAX_PROPS 64
#define MAX_ELEMS 16
#define MAX_POLY 256 /* corners of one face */

typedef struct {
    int type;      /* scalar type, or the list's item type */
    int count_type; /* T_NONE unless a list */
    int role;      /* 0 none, 1 x, 2 y, 3 z, 4 face indices */
} prop;

typedef struct {
    char name[32];
    uint64_t count;
    prop props[MAX_PROPS];
    int nprops;
} elem;

typedef struct {
    const unsigned char *p, *end;
    int format;
} cursor;

static int type_of(const char *s)
{
    static const char *const names[][2] = {{"char", "int8"},   {"uchar", "uint8"},  {"short", "int16"},
                                           {"ushort", "uint16"}, {"int", "int32"},    {"uint", "uint32"},
                                           {"float", "float32"}, {"double", "float64"}};
    for (int i = 0; i < 8; i++)
        if (strcmp(s, names[i][0]) == 0 || strcmp(s, names[i][1]) == 0) return T_I8 + i;
    return T_NONE;
}

static const int type_size[] = {0, 1, 1, 2, 2, 4, 4, 4, 8};

/* Reads one scalar of type t; 0 on success. */
static int read_value(cursor *c, int t, double *out)
{
    if (c->format == F_ASCII) {
        while (c->p < c->end && (*c->p == ' ' || *c->p == '\t' || *c->p == '\n' || *c->p == '\r')) c->p++;
        char tok[64];
        size_t k = 0;
        while (c->p < c->end && k + 1 < sizeof tok && *c->p > ' ') tok[k++] = (char)*c->p++;
        tok[k] = 0;
        if (k == 0) return -1;
        char *e;
        *out = strtod(tok, &e);
        return *e ? -1 : 0;
    }
    int sz = type_size[t];
    if (c->end - c->p < sz) return -1;
    unsigned char b[8];
    for (int i = 0; i < sz; i++) b[i] = c->p[c->format == F_LE ? i : sz - 1 - i];
    c->p += sz;
    switch (t) {
    case T_I8: *out = (int8_t)b[0]; break;
    case T_U8: *out = b[0]; break;
    case T_I16: { int16_t v; memcpy(&v, b, 2); *out = v; break; }
    case T_U16: { uint16_t v; memcpy(&v, b, 2); *out = v; break; }
    case T_I32: { int32_t v; memcpy(&v, b, 4); *out = v; break; }
    case T_U32: { uint32_t v; memcpy(&v, b, 4); *out = v; break; }
    case T_F32: { float v; memcpy(&v, b, 4); *out = v; break; }
    default: { double v; memcpy(&v, b, 8); *out = v; break; }
    }
    return 0;
}

/* Splits the header into elements; returns the offset of the body or -1. */
static long parse_header(const char *path, const unsigned char *buf, size_t n, elem *el, int *nel, int *format)
{
    size_t pos = 0;
    int line_no = 0, have_format = 0;
    *nel = 0;
    while (pos < n) {
        char line[256];
        size_t k = 0;
        while (pos < n && buf[pos] != '\n') {
            if (k + 1 < sizeof line) line[k++] = (char)buf[pos];
            pos++;
        }
        if (pos < n) pos++;
        while (k && line[k - 1] == '\r') k--;
        line[k] = 0;
        line_no++;
        char w[4][64] = {{0}};
        int nw = 0;
        char *save = NULL;
        for (char *t = strtok_r(line, " \t", &save); t && nw < 4; t = strtok_r(NULL, " \t", &save)) {
            snprintf(w[nw], sizeof w[nw], "%.63s", t);
            nw++;
        }
        if (line_no == 1) {
            if (strcmp(w[0], "ply") != 0) return sv_fail("%s: not a PLY file", path), -1;
            continue;
        }
        if (nw == 0 || strcmp(w[0], "comment") == 0 || strcmp(w[0], "obj_info") == 0) continue;
        if (strcmp(w[0], "format") == 0) {
            *format = strcmp(w[1], "ascii") == 0                  ? F_ASCII
                      : strcmp(w[1], "binary_little_endian") == 0 ? F_LE
                      : strcmp(w[1], "binary_big_endian") == 0    ? F_BE
                                                                  : -1;
            if (*format < 0) return sv_fail("%s: unknown PLY format '%s'", path, w[1]), -1;
            have_format = 1;
        } else if (strcmp(w[0], "element") == 0) {
            if (*nel == MAX_ELEMS) return sv_fail("%s: too many PLY elements", path), -1;
            char *e;
            unsigned long long c = strtoull(w[2], &e, 10);
            if (nw < 3 || *e || w[2][0] == '-') return sv_fail("%s: bad PLY element line %d", path, line_no), -1;
            elem *x = &el[(*nel)++];
            memset(x, 0, sizeof *x);
            snprintf(x->name, sizeof x->name, "%.31s", w[1]);
            x->count = c;
        } else if (strcmp(w[0], "property") == 0) {
            if (*nel == 0) return sv_fail("%s: PLY property before any element", path), -1;
            elem *x = &el[*nel - 1];
            if (x->nprops == MAX_PROPS) return sv_fail("%s: too many PLY properties", path), -1;
            prop *p = &x->props[x->nprops++];
            memset(p, 0, sizeof *p);
            if (strcmp(w[1], "list") == 0) {
                p->count_type = type_of(w[2]);
                p->type = type_of(w[3]);
                if (!p->count_type || !p->type || nw < 4) return sv_fail("%s: bad PLY list property", path), -1;
                /* the face's first list holds its corners (vertex_indices or vertex_index) */
                int first = 1;
                for (int j = 0; j + 1 < x->nprops; j++) first &= !x->props[j].count_type;
                if (strcmp(x->name, "face") == 0 && first) p->role = 4;
            } else {
                p->type = type_of(w[1]);
                if (!p->type) return sv_fail("%s: unknown PLY type '%s'", path, w[1]), -1;
                const char *name = w[2];
                if (strcmp(x->name, "vertex") == 0 && name[0] && !name[1] && name[0] >= 'x' && name[0] <= 'z')
                    p->role = 1 + name[0] - 'x';
            }
        } else if (strcmp(w[0], "end_header") == 0) {
            if (!have_format) return sv_fail("%s: PLY header without format line", path), -1;
            return (long)pos;
        } else {
            return sv_fail("%s: unknown PLY header line %d ('%s')", path, line_no, w[0]), -1;
        }
    }
    return sv_fail("%s: PLY header has no end_header (truncated file?)", path), -1;
}

int sv_ply_parse(const char *path, const unsigned char *buf, size_t n, sv_mesh *m)
{
    memset(m, 0, sizeof *m);
    elem el[MAX_ELEMS];
    int nel, format = F_ASCII;
    long body = parse_header(path, buf, n, el, &nel, &format);
    if (body < 0) return -1;
    uint64_t nv = 0, nf = 0;
    for (int i = 0; i < nel; i++) {
        /* every record takes at least one byte: counts beyond the file are lies */
        if (el[i].count > n) return sv_fail("%s: PLY element '%s' claims %llu records, more than the file holds", path,
                                            el[i].name, (unsigned long long)el[i].count);
        for (int j = 0; j < i; j++)
            if (strcmp(el[i].name, el[j].name) == 0)
                return sv_fail("%s: PLY element '%s' declared twice", path, el[i].name);
        if (strcmp(el[i].name, "vertex") == 0) {
            int roles = 0;
            for (int j = 0; j < el[i].nprops; j++)
                if (el[i].props[j].role) roles |= 1 << el[i].props[j].role;
            if (roles != (1 << 1 | 1 << 2 | 1 << 3)) return sv_fail("%s: PLY vertices lack x, y or z", path);
            nv = el[i].count;
        }
        if (strcmp(el[i].name, "face") == 0) nf = el[i].count;
    }
    if (nv > UINT32_MAX) return sv_fail("%s: too many vertices", path);
    /* faces with more than 3 corners become several triangles: grow as needed */
    size_t cap = nf ? nf : 1;
    if (sv_mesh_alloc(m, nv, cap)) return -1;
    m->nfaces = 0;
    cursor c = {buf + body, buf + n, format};
    for (int i = 0; i < nel; i++) {
        elem *x = &el[i];
        int is_vertex = strcmp(x->name, "vertex") == 0;
        for (uint64_t r = 0; r < x->count; r++) {
            for (int j = 0; j < x->nprops; j++) {
                prop *p = &x->props[j];
                double v;
                if (!p->count_type) {
                    if (read_value(&c, p->type, &v)) goto truncated;
                    if (is_vertex && p->role) m->verts[3 * r + (size_t)(p->role - 1)] = (float)v;
                    continue;
                }
                double cnt;
                if (read_value(&c, p->count_type, &cnt)) goto truncated;
                if (!(cnt >= 0 && cnt <= MAX_POLY) || cnt != floor(cnt))
                    return sv_mesh_free(m), sv_fail("%s: PLY list of %g items", path, cnt);
                uint32_t idx[MAX_POLY];
                for (int q = 0; q < (int)cnt; q++) {
                    if (read_value(&c, p->type, &v)) goto truncated;
                    idx[q] = v >= 0 && v <= UINT32_MAX && v == floor(v) ? (uint32_t)v : UINT32_MAX;
                }
                if (p->role != 4) continue;
                for (int q = 2; q < (int)cnt; q++) {
                    if (m->nfaces == cap) {
                        size_t nc = 2 * cap;
                        uint32_t *g = realloc(m->faces, nc * 3 * sizeof *g);
                        if (!g) return sv_mesh_free(m), sv_fail("out of memory reading %s", path);
                        m->faces = g;
                        cap = nc;
                    }
                    uint32_t *t = m->faces + 3 * m->nfaces++;
                    t[0] = idx[0], t[1] = idx[q - 1], t[2] = idx[q];
                }
            }
        }
    }
    return 0;
truncated:
    sv_mesh_free(m);
    return sv_fail("%s: PLY data ends early (truncated file?)", path);
}
