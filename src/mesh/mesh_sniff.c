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

int sv_stl_is_ascii(const unsigned char *head, size_t n, long long size)
{
    if (!(n >= 5 && memcmp(head, "solid", 5) == 0 && memchr(head, '\n', n) && size > 84)) return 0;
    /* ASCII, unless the binary size rule holds (binary files may start with "solid") */
    if (n < 84) return 1;
    uint32_t c = head[80] | head[81] << 8 | head[82] << 16 | (uint32_t)head[83] << 24;
    return 84 + 50ull * c != (unsigned long long)size;
}

static int sniff_stl(const char *path, const unsigned char *head, size_t n, long long size)
{
    if (sv_stl_is_ascii(head, n, size)) return 0;
    if (size < 84) return sv_fail("%s: too short for a binary STL file", path);
    uint32_t c = head[80] | head[81] << 8 | head[82] << 16 | (uint32_t)head[83] << 24;
    if (84 + 50ull * c > (unsigned long long)size)
        return sv_fail("%s: binary STL claims %u triangles, more than the file holds", path, c);
    return 0;
}

int sv_mesh_sniff(const char *path, const unsigned char *head, size_t n, long long size)
{
    if (sv_path_has_ext(path, ".ply")) return sniff_ply(path, head, n, size);
    if (sv_path_has_ext(path, ".stl")) return sniff_stl(path, head, n, size);
    return 0; /* OBJ and OFF are read by our readers (text_read.c), which trust nothing */
}
