/* The kernel sources (the .cl files in cl/), embedded at build time by cl/embed.cmake into a
 * generated cl_sources.c (nothing is read from disk at run time). */
#ifndef SIRVDB_CL_SOURCES_H
#define SIRVDB_CL_SOURCES_H

typedef struct sv_cl_embedded {
    const char *name; /* file name without ".cl" */
    const char *text; /* NUL-terminated source */
} sv_cl_embedded;

/* Terminated by an entry with name == NULL. */
extern const sv_cl_embedded sv_cl_embedded_sources[];

#endif
