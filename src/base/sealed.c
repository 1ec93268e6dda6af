#include "sealed.h"

#include <string.h>

#include "checksum.h"

void sv_sealed_head(const char magic[8], const uint8_t key[32], const uint8_t *payload, size_t len,
                    uint8_t head[SV_SEALED_HEAD])
{
    memcpy(head, magic, 8);
    memcpy(head + 8, key, 32);
    for (int i = 0; i < 8; i++) head[40 + i] = (uint8_t)((uint64_t)len >> (8 * i));
    sv_sha256(payload, len, head + 48);
}

int sv_sealed_open(const uint8_t *buf, size_t n, const char magic[8], const uint8_t key[32], size_t max,
                   const uint8_t **payload, size_t *len)
{
    *payload = NULL, *len = 0;
    if (n < SV_SEALED_HEAD || memcmp(buf, magic, 8) || memcmp(buf + 8, key, 32)) return -1;
    uint64_t l = 0;
    for (int i = 0; i < 8; i++) l |= (uint64_t)buf[40 + i] << (8 * i);
    if (l > max || l != n - SV_SEALED_HEAD) return -1; /* nothing missing, nothing after */
    uint8_t digest[32];
    sv_sha256(buf + SV_SEALED_HEAD, (size_t)l, digest);
    if (memcmp(digest, buf + 48, 32)) return -1;
    *payload = buf + SV_SEALED_HEAD, *len = (size_t)l;
    return 0;
}
