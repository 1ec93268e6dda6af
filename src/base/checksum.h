/* Checksums of byte strings: CRC-32 guards files against corruption, SHA-256 names a
 * model file (a compressed stream records the id of the model it needs). */
#ifndef SIRVDB_CHECKSUM_H
#define SIRVDB_CHECKSUM_H

#include <stddef.h>
#include <stdint.h>

/* CRC-32/ISO-HDLC (zlib's and PNG's): CRC of "123456789" is 0xCBF43926. */
uint32_t sv_crc32(const uint8_t *p, size_t n);

/* SHA-256 (FIPS 180-4) of p[0..n-1] into out. */
void sv_sha256(const uint8_t *p, size_t n, uint8_t out[32]);

#endif
