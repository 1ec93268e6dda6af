/* Little-endian fixed-width fields of our file formats, read and written byte by byte
 * (no alignment, no host byte order). Floats travel as their IEEE 754 bit patterns. */
#ifndef SIRVDB_BYTES_H
#define SIRVDB_BYTES_H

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

#endif
