/* OpenCL device selection, context and queue, program builds from embedded sources.
 * OpenCL 1.2 API only. Every function records one message (error.h) on failure. */
#ifndef SIRVDB_CL_DEVICE_H
#define SIRVDB_CL_DEVICE_H

#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#include <CL/cl.h>
#include <stddef.h>
#include <stdint.h>

/* One device as `sirvdb devices` would list it. */
typedef struct sv_cl_device_info {
    int index;              /* position in the flat list over all platforms */
    char name[128];
    char platform[128];
    const char *type;       /* "gpu", "cpu", "accelerator" or "other" */
    unsigned compute_units;
    unsigned wide;          /* 1: a float16 fits one register (native float width >= 16) */
    uint64_t global_mem;    /* bytes */
    cl_platform_id platform_id;
    cl_device_id device_id;
} sv_cl_device_info;

/* Work-items of an SConv3 16->16 gather (forward or input gradient) over n voxels: where a
 * float16 is one register the kernels take two voxels each (cl/gather16.cl gather27_16x2). */
static inline size_t sv_cl_gather16_items(unsigned wide, size_t n) { return wide ? (n + 1) / 2 : n; }

/* An opened device: context and one in-order queue. */
typedef struct sv_cl {
    sv_cl_device_info info;
    cl_context ctx;
    cl_command_queue queue;
} sv_cl;

/* Fills up to max entries of out with every device of every platform and returns how
 * many there are in all (may exceed max), or -1 when there is no OpenCL platform. */
int sv_cl_list(sv_cl_device_info *out, int max);

/* Opens a device. selector: a decimal index into sv_cl_list's order ("0"), a type
 * ("gpu", "cpu", "accelerator"), or a case-insensitive substring of the device name.
 * NULL: the SIRVDB_DEVICE environment variable; unset or empty: the first GPU, else
 * the first CPU. Returns 0, or -1 with an error recorded. */
int sv_cl_open(sv_cl *cl, const char *selector);

/* Releases the queue and context (safe on a zeroed or failed sv_cl). */
void sv_cl_close(sv_cl *cl);

/* A read-write buffer of bytes (at least 4) on the device, or NULL with *err set. On a CPU
 * device a large one lives on huge pages (huge_alloc.h): fewer page faults and TLB misses. */
cl_mem sv_cl_buffer(const sv_cl *cl, size_t bytes, cl_int *err);

/* Builds one program from n source strings with the given options (may be NULL).
 * On a failed build the error holds the first part of the build log. */
int sv_cl_build(const sv_cl *cl, const char *const *sources, int n, const char *options,
                cl_program *out);

/* Builds one program from the embedded sources names[0..nsrc-1] (cl/NAME.cl) and creates
 * its kernels kernel_names[0..nk-1] into k (unset entries stay NULL on failure, for the
 * caller's free function to release what was made). */
int sv_cl_build_kernels(const sv_cl *cl, const char *const *names, int nsrc,
                        const char *const *kernel_names, int nk, cl_program *prog, cl_kernel *k);

/* The text of an embedded cl/NAME.cl (name without ".cl"), or NULL. */
const char *sv_cl_source(const char *name);

/* One kernel argument: its size and a pointer to its value (SV_CL_ARG(x) for a variable). */
typedef struct sv_cl_arg {
    size_t size;
    const void *p;
} sv_cl_arg;
#define SV_CL_ARG(x) {sizeof(x), &(x)}

/* Sets kernel k's arguments and enqueues items work-items in groups of local (items
 * rounded up to a multiple; the kernel checks its bound); name labels errors. items 0
 * only sets the arguments. Returns 0 or -1. */
int sv_cl_launch(const sv_cl *cl, cl_kernel k, const char *name, size_t items, size_t local,
                 const sv_cl_arg *args, int nargs);

/* Checks n rows of cin -> cout channels fit one launch's 32-bit index maths. */
int sv_cl_check_rows(size_t n, int cin, int cout);

/* The OpenCL error code's name ("CL_OUT_OF_RESOURCES"), or "CL_ERROR(<n>)". */
const char *sv_cl_errstr(cl_int err);

#endif
