/* Opening the backend the network runs on, by the name a user gives (`--device`): the
 * plain C reference ("ref") or an OpenCL device with its kernels. */
#ifndef SIRVDB_BACKEND_H
#define SIRVDB_BACKEND_H

#include "cl_device.h"
#include "nn_backend_cl.h"
#include "snc_net.h"

typedef struct sv_backend {
    sv_cl cl;
    sv_cl_nn nn;
    sv_cl_nn_bwd bwd; /* built by sv_backend_add_backward */
    sv_nn_backend be; /* what the network calls */
    char name[160];   /* "C reference" or "OpenCL <device>" */
} sv_backend;

/* device: "ref", or as sv_cl_open (NULL: SIRVDB_DEVICE, else the first GPU, else the
 * CPU). Returns 0 or -1 (the error suggests --device ref). */
int sv_backend_open(const char *device, sv_backend *b);

/* Gives an opened backend its backward ops too, for training (the OpenCL backward kernels
 * are built here; the C reference has them always). Returns 0 or -1. */
int sv_backend_add_backward(sv_backend *b);

/* Releases what sv_backend_open made (a zeroed b is fine). */
void sv_backend_close(sv_backend *b);

#endif
