#include "backend.h"

#include <stdio.h>
#include <string.h>

#include "error.h"

int sv_backend_open(const char *device, sv_backend *b)
{
    memset(b, 0, sizeof *b);
    if (device && !strcmp(device, "ref")) {
        sv_nn_backend_ref(&b->be);
        snprintf(b->name, sizeof b->name, "C reference");
        return 0;
    }
    if (sv_cl_open(&b->cl, device) || sv_cl_nn_init(&b->nn, &b->cl)) {
        sv_fail("%s (or run with --device ref, the slow C reference)", sv_last_error());
        sv_cl_close(&b->cl);
        return -1;
    }
    sv_nn_backend_cl(&b->be, &b->nn, NULL);
    snprintf(b->name, sizeof b->name, "OpenCL %s", b->cl.info.name);
    return 0;
}

int sv_backend_add_backward(sv_backend *b)
{
    if (!b->be.ctx || b->be.bctx) return 0; /* the C reference, or done already */
    if (sv_cl_nn_bwd_init(&b->bwd, &b->cl)) return -1;
    sv_nn_backend_cl(&b->be, &b->nn, &b->bwd);
    return 0;
}

void sv_backend_close(sv_backend *b)
{
    if (b->be.ctx) sv_cl_nn_bwd_free(&b->bwd), sv_cl_nn_free(&b->nn), sv_cl_close(&b->cl);
    memset(b, 0, sizeof *b);
}
