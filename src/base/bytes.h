/* Little-endian fixed-width fields of our file formats, read and written byte by byte
 * (no alignment, no host byte order). Floats travel as their IEEE 754 bit patterns. */
#ifndef SIRVDB_BYTES_H
#define SIRVDB_BYTES_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

static inline void sv_put_u16(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}
static inline void sv_put_u32(uint8_t *p, uint32_t v)
{
    for (int k = 0; k < 4; k++) p[k] = (uint8_t)(v >> (8 * k));
}
static inline void sv_put_u64(uint8_t *p, uint64_t v)
{
    for (int k = 0; k < 8; k++) p[k] = (uint8_t)(v >> (8 * k));
}
static inline void sv_put_f32(uint8_t *p, float f)
{
    uint32_t v;
    memcpy(&v, &f, 4);
    sv_put_u32(p, v);
}
static inline void sv_put_f64(uint8_t *p, double f)
{
    uint64_t v;
    memcpy(&v, &f, 8);
    sv_put_u64(p, v);
}
static inline uint32_t sv_get_u16(const uint8_t *p) { return (uint32_t)p[0] | (uint32_t)p[1] << 8; }
static inline uint32_t sv_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static inline uint64_t sv_get_u64(const uint8_t *p)
{
    return (uint64_t)sv_get_u32(p) | (uint64_t)sv_get_u32(p + 4) << 32;
}
static inline float sv_get_f32(const uint8_t *p)
{
    uint32_t v = sv_get_u32(p);
    float f;
    memcpy(&f, &v, 4);
    return f;
}
static inline double sv_get_f64(const uint8_t *p)
{
    uint64_t v = sv_get_u64(p);
    double f;
    memcpy(&f, &v, 8);
    return f;
}

/* Unsigned LEB128 varints: 7 bits per byte, low bits first, the top bit set on every byte
 * but the last. put writes at most 10 bytes and returns how many. */
static inline size_t sv_put_varint(uint8_t *p, uint64_t v)
{
    size_t k = 0;
    for (; v >= 128; v >>= 7) p[k++] = (uint8_t)(v | 128);
    p[k++] = (uint8_t)v;
    return k;
}
/* Reads one varint from p[0..n): the bytes it took, or 0 when it runs past n or past 9
 * bytes (63 bits: no value of ours is larger, and a hostile run of 0x80 stops here). */
static inline size_t sv_get_varint(const uint8_t *p, size_t n, uint64_t *v)
{
    uint64_t x = 0;
    for (size_t k = 0; k < n && k < 9; k++) {
        x |= (uint64_t)(p[k] & 127) << (7 * k);
        if (!(p[k] & 128)) {
            *v = x;
            return k + 1;
        }
    }
    return 0;
}

#endif
