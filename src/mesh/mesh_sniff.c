#include "mesh_sniff.h"

#include <stdint.h>
#include <string.h>

#include "error.h"

int sv_stl_is_ascii(const unsigned char *head, size_t n, long long size)
{
    if (!(n >= 5 && memcmp(head, "solid", 5) == 0 && memchr(head, '\n', n) && size > 84)) return 0;
    /* ASCII, unless the binary size rule holds (binary files may start with "solid") */
    if (n < 84) return 1;
    uint32_t c = head[80] | head[81] << 8 | head[82] << 16 | (uint32_t)head[83] << 24;
    return 84 + 50ull * c != (unsigned long long)size;
}

int sv_stl_sniff(const char *path, const unsigned char *head, size_t n, long long size)
{
    if (sv_stl_is_ascii(head, n, size)) return 0;
    if (size < 84) return sv_fail("%s: too short for a binary STL file", path);
    uint32_t c = head[80] | head[81] << 8 | head[82] << 16 | (uint32_t)head[83] << 24;
    if (84 + 50ull * c > (unsigned long long)size)
        return sv_fail("%s: binary STL claims %u triangles, more than the file holds", path, c);
    return 0;
}
