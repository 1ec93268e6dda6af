/* The OpenCL implementation of the backend interface (nn_backend.h) over the kernels of
 * nn_cl.h and nn_cl_bwd.h. */
#ifndef SIRVDB_NN_BACKEND_CL_H
#define SIRVDB_NN_BACKEND_CL_H

#include "nn_backend.h"
#include "nn_cl.h"
#include "nn_cl_bwd.h"

/* The OpenCL backend on initialised kernels (nn_cl.h); nn must outlive be. bwd: NULL for
 * inference only, else initialised backward kernels (nn_cl_bwd.h) on the same device,
 * which must outlive be too. */
void sv_nn_backend_cl(sv_nn_backend *be, sv_cl_nn *nn, sv_cl_nn_bwd *bwd);

#endif
