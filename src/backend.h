/* Opening the backend the network runs on, by the name a user gives (`--device`): the
 * plain C reference ("ref") or an OpenCL device with its kernels. */
#ifndef SIRVDB_BACKEND_H
#define SIRVDB_BACKEND_H

#include "cl_device.h"
#include "nn_cl.h"
#include "snc_net.h"

typedef struct sv_backend {
    sv_cl cl;
    sv_cl_nn nn;
    sv_nn_backend be; /* what the network calls */
    char name[160];   /* "C reference" or "OpenCL <device>" */
} sv_backend;

/* device: "ref", or as sv_cl_open (NULL: SIRVDB_DEVICE, else the first GPU, else the
 * CPU). Returns 0 or -1 (the error suggests --device ref). */
int sv_backend_open(const char *device, sv_backend *b);

/* Releases what sv_backend_open made (a zeroed b is fine). */
void sv_backend_close(sv_backend *b);

#endif
