/* File paths: extensions, and atomic output through a temporary file. */
#ifndef SIRVDB_PATH_UTIL_H
#define SIRVDB_PATH_UTIL_H

#include <stddef.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* 1 if path ends in ext (e.g. ".vdb"), compared without case. */
int sv_path_has_ext(const char *path, const char *ext);

/* Creates a new hidden temporary file for an output to path, in path's folder, with an
 * unpredictable name and exclusive creation (mkstemp: an existing file or symlink there
 * is never opened); tmp (size n) gets its name. An existing path that is not a regular
 * file (a symlink, a device, a folder) is refused rather than replaced. Returns the open
 * descriptor, or -1. */
int sv_tmp_create(const char *path, char *tmp, size_t n);

/* sv_tmp_create as a stdio stream for writing ("wb"); NULL on failure (nothing left). */
FILE *sv_tmp_fopen(const char *path, char *tmp, size_t n);

/* The check sv_tmp_create makes on path, for commands to fail before the work. */
int sv_output_ok(const char *path);

/* Renames tmp onto path (removing tmp on failure). */
int sv_commit_tmp(const char *tmp, const char *path);

/* Writes buf[0..n-1] to path through a temporary file renamed into place, so a failure
 * never leaves a partial file. Returns 0 or -1. */
int sv_write_file(const char *path, const void *buf, size_t n);

/* Reads a whole file into a malloc'd *buf (*n bytes; never NULL on success), refusing
 * files over max bytes with an error that names `kind`. Returns 0 or -1. */
int sv_read_file(const char *path, size_t max, const char *kind, unsigned char **buf, size_t *n);

/* sv_read_file from an open stream (stdin for `-`), named name in errors. */
int sv_read_stream(FILE *f, const char *name, size_t max, const char *kind, unsigned char **buf, size_t *n);

/* Writes buf[0..n-1] to stdout (for `-`), refusing a terminal (kind names the data in
 * the error). Returns 0 or -1. */
int sv_write_stdout(const void *buf, size_t n, const char *kind);

/* 1 if a file exists at path. */
int sv_file_exists(const char *path);

/* Size of a file in bytes, or -1. */
long long sv_file_size(const char *path);

#ifdef __cplusplus
}
#endif
#endif
