/* A per-user cache of built OpenCL programs, so a command does not pay the driver's
 * compile (or, with PoCL, its preprocessing of the source to find its own cache) each
 * time it starts. Folder: $SIRVDB_CL_CACHE, else $XDG_CACHE_HOME/sirvdb/cl, else
 * ~/.cache/sirvdb/cl; SIRVDB_CL_CACHE=off (or 0) turns it off. Entries are keyed by the
 * SHA-256 of platform, device, driver version, options and sources, and checked by a
 * digest of their contents before use; the folder keeps the 16 most recently written. */
#ifndef SIRVDB_CL_CACHE_H
#define SIRVDB_CL_CACHE_H

#include <stdint.h>

#include "cl_device.h"

/* The key of a build of sources[0..n-1] with options on cl's device. Returns 0 or -1. */
int sv_cl_cache_key(const sv_cl *cl, const char *const *sources, int n, const char *options, uint8_t key[32]);

/* Builds *out from the cached binary of key. Returns 0, or -1 (no entry, a corrupt one,
 * or one the driver refuses: build from source then), recording no error. */
int sv_cl_cache_load(const sv_cl *cl, const uint8_t key[32], const char *options, cl_program *out);

/* Stores the built program p under key (best effort: failures are silent). */
void sv_cl_cache_store(const uint8_t key[32], cl_program p);

/* 1 when the last sv_cl_cache_load in this process found a usable entry, else 0. */
int sv_cl_cache_last_hit(void);

#endif
