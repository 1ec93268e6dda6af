#include "cl_device.h"
#include "cl_cache.h"

#include <ctype.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "embedded.h"
#include "error.h"
#include "huge_alloc.h"

#define MAX_PLATFORMS 16
#define MAX_DEVICES 64

const char *sv_cl_errstr(cl_int err)
{
    switch (err) {
#define E(x) case x: return #x;
    E(CL_SUCCESS) E(CL_DEVICE_NOT_FOUND) E(CL_DEVICE_NOT_AVAILABLE)
    E(CL_COMPILER_NOT_AVAILABLE) E(CL_MEM_OBJECT_ALLOCATION_FAILURE)
    E(CL_OUT_OF_RESOURCES) E(CL_OUT_OF_HOST_MEMORY) E(CL_BUILD_PROGRAM_FAILURE)
    E(CL_INVALID_VALUE) E(CL_INVALID_DEVICE) E(CL_INVALID_CONTEXT)
    E(CL_INVALID_COMMAND_QUEUE) E(CL_INVALID_MEM_OBJECT) E(CL_INVALID_PROGRAM)
    E(CL_INVALID_PROGRAM_EXECUTABLE) E(CL_INVALID_KERNEL_NAME) E(CL_INVALID_KERNEL)
    E(CL_INVALID_ARG_INDEX) E(CL_INVALID_ARG_VALUE) E(CL_INVALID_ARG_SIZE)
    E(CL_INVALID_KERNEL_ARGS) E(CL_INVALID_WORK_DIMENSION)
    E(CL_INVALID_WORK_GROUP_SIZE) E(CL_INVALID_WORK_ITEM_SIZE)
    E(CL_INVALID_GLOBAL_OFFSET) E(CL_INVALID_BUFFER_SIZE) E(CL_INVALID_OPERATION)
    E(CL_INVALID_BUILD_OPTIONS)
#undef E
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR";
    default: {
        static _Thread_local char buf[32];
        snprintf(buf, sizeof buf, "CL_ERROR(%d)", (int)err);
        return buf;
    }
    }
}

static const char *type_name(cl_device_type t)
{
    if (t & CL_DEVICE_TYPE_GPU) return "gpu";
    if (t & CL_DEVICE_TYPE_CPU) return "cpu";
    if (t & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
    return "other";
}

static int no_platform(cl_int err)
{
    return sv_fail("no OpenCL platform found (%s): install an OpenCL driver, for the CPU "
                   "apt-get install pocl-opencl-icd",
                   sv_cl_errstr(err));
}

int sv_cl_list(sv_cl_device_info *out, int max)
{
    cl_platform_id plats[MAX_PLATFORMS];
    cl_uint np = 0;
    cl_int err = clGetPlatformIDs(MAX_PLATFORMS, plats, &np);
    if (err != CL_SUCCESS || np == 0) return no_platform(err);
    int total = 0;
    for (cl_uint p = 0; p < np && p < MAX_PLATFORMS; p++) {
        cl_device_id devs[MAX_DEVICES];
        cl_uint nd = 0;
        if (clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, MAX_DEVICES, devs, &nd) != CL_SUCCESS)
            continue; /* a platform without devices is not an error */
        for (cl_uint d = 0; d < nd && d < MAX_DEVICES; d++, total++) {
            if (total >= max) continue;
            sv_cl_device_info *o = &out[total];
            memset(o, 0, sizeof *o);
            o->index = total;
            o->platform_id = plats[p];
            o->device_id = devs[d];
            clGetPlatformInfo(plats[p], CL_PLATFORM_NAME, sizeof o->platform - 1, o->platform, NULL);
            clGetDeviceInfo(devs[d], CL_DEVICE_NAME, sizeof o->name - 1, o->name, NULL);
            cl_device_type t = 0;
            cl_uint cu = 0, width = 0;
            cl_ulong mem = 0;
            clGetDeviceInfo(devs[d], CL_DEVICE_TYPE, sizeof t, &t, NULL);
            clGetDeviceInfo(devs[d], CL_DEVICE_MAX_COMPUTE_UNITS, sizeof cu, &cu, NULL);
            clGetDeviceInfo(devs[d], CL_DEVICE_GLOBAL_MEM_SIZE, sizeof mem, &mem, NULL);
            clGetDeviceInfo(devs[d], CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT, sizeof width, &width, NULL);
            o->type = type_name(t);
            o->compute_units = cu;
            o->wide = width >= 16;
            o->global_mem = mem;
        }
    }
    return total;
}

static int contains_nocase(const char *hay, const char *needle)
{
    size_t n = strlen(needle);
    for (; *hay; hay++) {
        size_t i = 0;
        while (i < n && hay[i] && tolower((unsigned char)hay[i]) == tolower((unsigned char)needle[i]))
            i++;
        if (i == n) return 1;
    }
    return n == 0;
}

static int is_index(const char *s)
{
    if (!*s) return 0;
    for (; *s; s++)
        if (!isdigit((unsigned char)*s)) return 0;
    return 1;
}

int sv_cl_open(sv_cl *cl, const char *selector)
{
    memset(cl, 0, sizeof *cl);
    sv_cl_device_info devs[MAX_DEVICES];
    int n = sv_cl_list(devs, MAX_DEVICES);
    if (n < 0) return -1;
    if (n > MAX_DEVICES) n = MAX_DEVICES;
    if (n == 0) return sv_fail("OpenCL platforms found but no devices: install an OpenCL driver, "
                               "for the CPU apt-get install pocl-opencl-icd");
    if (!selector) selector = getenv("SIRVDB_DEVICE");
    int pick = -1;
    if (!selector || !*selector) {
        for (int i = 0; i < n && pick < 0; i++)
            if (!strcmp(devs[i].type, "gpu")) pick = i;
        for (int i = 0; i < n && pick < 0; i++)
            if (!strcmp(devs[i].type, "cpu")) pick = i;
        if (pick < 0) pick = 0;
    } else if (is_index(selector)) {
        long i = strtol(selector, NULL, 10);
        if (i >= n) return sv_fail("OpenCL device %s: there are only %d device(s)", selector, n);
        pick = (int)i;
    } else {
        for (int i = 0; i < n && pick < 0; i++)
            if (!strcmp(selector, devs[i].type)) pick = i;
        for (int i = 0; i < n && pick < 0; i++)
            if (contains_nocase(devs[i].name, selector)) pick = i;
        if (pick < 0)
            return sv_fail("no OpenCL device matches \"%s\" (an index, gpu, cpu, or part of a "
                           "device name)", selector);
    }
    cl->info = devs[pick];
    cl_int err;
    cl_context_properties props[] = {CL_CONTEXT_PLATFORM, (cl_context_properties)cl->info.platform_id, 0};
    cl->ctx = clCreateContext(props, 1, &cl->info.device_id, NULL, NULL, &err);
    if (err != CL_SUCCESS) {
        cl->ctx = NULL;
        return sv_fail("OpenCL device %s: clCreateContext: %s", cl->info.name, sv_cl_errstr(err));
    }
    cl->queue = clCreateCommandQueue(cl->ctx, cl->info.device_id, 0, &err);
    if (err != CL_SUCCESS) {
        cl->queue = NULL;
        sv_cl_close(cl);
        return sv_fail("OpenCL device %s: clCreateCommandQueue: %s", cl->info.name, sv_cl_errstr(err));
    }
    return 0;
}

void sv_cl_close(sv_cl *cl)
{
    if (cl->queue) clReleaseCommandQueue(cl->queue);
    if (cl->ctx) clReleaseContext(cl->ctx);
    cl->queue = NULL;
    cl->ctx = NULL;
}

int sv_cl_build(const sv_cl *cl, const char *const *sources, int n, const char *options,
                cl_program *out)
{
    cl_int err;
    *out = NULL;
    uint8_t key[32];
    int keyed = sv_cl_cache_key(cl, sources, n, options, key) == 0;
    if (keyed && sv_cl_cache_load(cl, key, options, out) == 0) return 0;
    cl_program p = clCreateProgramWithSource(cl->ctx, (cl_uint)n, (const char **)sources, NULL, &err);
    if (err != CL_SUCCESS) return sv_fail("clCreateProgramWithSource: %s", sv_cl_errstr(err));
    err = clBuildProgram(p, 1, &cl->info.device_id, options ? options : "", NULL, NULL);
    if (err != CL_SUCCESS) {
        char log[400] = "";
        size_t len = 0;
        clGetProgramBuildInfo(p, cl->info.device_id, CL_PROGRAM_BUILD_LOG, sizeof log - 1, log, &len);
        if (len == 0 || len > sizeof log - 1) {
            /* too long for the buffer: fetch it whole, keep the start */
            size_t full = 0;
            clGetProgramBuildInfo(p, cl->info.device_id, CL_PROGRAM_BUILD_LOG, 0, NULL, &full);
            char *big = full ? malloc(full + 1) : NULL;
            if (big && clGetProgramBuildInfo(p, cl->info.device_id, CL_PROGRAM_BUILD_LOG, full, big, NULL) == CL_SUCCESS) {
                big[full] = 0;
                snprintf(log, sizeof log, "%s", big);
            }
            free(big);
        }
        for (char *c = log; *c; c++)
            if (*c == '\n' || *c == '\r') *c = ' ';
        clReleaseProgram(p);
        return sv_fail("OpenCL program build failed (%s): %s", sv_cl_errstr(err), log);
    }
    if (keyed) sv_cl_cache_store(key, p);
    *out = p;
    return 0;
}

int sv_cl_build_kernels(const sv_cl *cl, const char *const *names, int nsrc,
                        const char *const *kernel_names, int nk, cl_program *prog, cl_kernel *k)
{
    const char *srcs[16];
    if (nsrc > 16) return sv_fail("too many kernel sources (%d)", nsrc);
    for (int i = 0; i < nsrc; i++)
        if (!(srcs[i] = sv_cl_source(names[i])))
            return sv_fail("kernel source cl/%s.cl is not embedded in this build", names[i]);
    /* -w: PoCL on CPUs without AVX-512 warns that every float16 argument "changes the ABI"
     * (74 lines on stderr at each first build); the kernels are checked warning-free with
     * clang -Wall -Wextra by the cl_warnings test instead. SV_NATIVE_FLOAT: the native
     * float vector width, by which the kernels size their accumulators (cl/gather16.cl). */
    char options[64];
    snprintf(options, sizeof options, "-cl-std=CL1.2 -w -DSV_NATIVE_FLOAT=%d", cl->info.wide ? 16 : 8);
    if (sv_cl_build(cl, srcs, nsrc, options, prog)) return -1;
    for (int i = 0; i < nk; i++) {
        cl_int err;
        k[i] = clCreateKernel(*prog, kernel_names[i], &err);
        if (err != CL_SUCCESS) {
            k[i] = NULL;
            return sv_fail("clCreateKernel %s: %s", kernel_names[i], sv_cl_errstr(err));
        }
    }
    return 0;
}

const char *sv_cl_source(const char *name)
{
    for (const sv_embedded *e = sv_cl_embedded_sources; e->name; e++)
        if (!strcmp(e->name, name)) return (const char *)e->data;
    return NULL;
}

int sv_cl_launch(const sv_cl *cl, cl_kernel k, const char *name, size_t items, size_t local,
                 const sv_cl_arg *args, int nargs)
{
    if (!k) return sv_fail("OpenCL kernel %s not initialised", name);
    for (int a = 0; a < nargs; a++) {
        cl_int err = clSetKernelArg(k, (cl_uint)a, args[a].size, args[a].p);
        if (err != CL_SUCCESS) return sv_fail("%s: argument %d: %s", name, a, sv_cl_errstr(err));
    }
    if (items == 0) return 0;
    size_t global = (items + local - 1) / local * local;
    cl_int err = clEnqueueNDRangeKernel(cl->queue, k, 1, NULL, &global, &local, 0, NULL, NULL);
    if (err != CL_SUCCESS) return sv_fail("%s: enqueue: %s", name, sv_cl_errstr(err));
    return 0;
}

int sv_cl_check_rows(size_t n, int cin, int cout)
{
    if (n > UINT_MAX / 27) return sv_fail("too many voxels for one launch (%zu)", n);
    if (cin < 1 || cout < 1 || cin > 4096 || cout > 4096) return sv_fail("bad channel counts %d -> %d", cin, cout);
    return 0;
}

static void CL_CALLBACK free_host(cl_mem m, void *host)
{
    (void)m;
    free(host);
}

cl_mem sv_cl_buffer(const sv_cl *cl, size_t bytes, cl_int *err)
{
    /* a CPU device's buffer is host memory anyway: a large one is ours, on huge pages
     * (huge_alloc.h), lent with CL_MEM_USE_HOST_PTR and freed when the device drops it */
    if (bytes >= SV_HUGE_MIN && !strcmp(cl->info.type, "cpu")) {
        void *host = sv_huge_alloc(bytes);
        cl_mem m = host ? clCreateBuffer(cl->ctx, CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, bytes, host, err) : NULL;
        if (m && *err == CL_SUCCESS && clSetMemObjectDestructorCallback(m, free_host, host) == CL_SUCCESS) return m;
        if (m && *err == CL_SUCCESS) clReleaseMemObject(m);
        free(host); /* not lent: the device's own allocation below */
    }
    return clCreateBuffer(cl->ctx, CL_MEM_READ_WRITE, bytes ? bytes : 4, NULL, err);
}
