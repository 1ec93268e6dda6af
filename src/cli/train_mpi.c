#include "train_mpi.h"

#include <stdlib.h>
#include <string.h>

#include "error.h"

#ifdef SIRVDB_MPI
#include <mpi.h>
#endif

static int rank, size = 1, joined;

/* mpirun's environment: OpenMPI (and PMIx launchers) name the job's size. */
static int under_mpirun(void)
{
    const char *v = getenv("OMPI_COMM_WORLD_SIZE");
    if (!v) v = getenv("PMIX_SIZE"), v = v ? v : getenv("PMI_SIZE");
    return v && atoi(v) > 1;
}

int sv_mpi_init(int *argc, char ***argv)
{
#ifdef SIRVDB_MPI
    if (!under_mpirun()) return 0;
    if (MPI_Init(argc, argv) != MPI_SUCCESS) return sv_fail("train: MPI_Init failed");
    joined = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    return 0;
#else
    (void)argc, (void)argv;
    if (under_mpirun())
        return sv_fail("train: launched by mpirun, but this sirvdb was built without MPI (install libopenmpi-dev "
                       "and rebuild)");
    return 0;
#endif
}

int sv_mpi_rank(void) { return rank; }
int sv_mpi_size(void) { return size; }

int sv_mpi_allgather(const void *send, size_t bytes, void *recv)
{
    if (size == 1) {
        memmove(recv, send, bytes);
        return 0;
    }
#ifdef SIRVDB_MPI
    /* in pieces that an int count holds */
    const size_t piece = (size_t)1 << 30;
    for (size_t off = 0; off < bytes; off += piece) {
        size_t n = bytes - off < piece ? bytes - off : piece;
        char *tmp = malloc(n * (size_t)size);
        if (!tmp) return sv_fail("train: out of memory exchanging gradients");
        int rc = MPI_Allgather((const char *)send + off, (int)n, MPI_BYTE, tmp, (int)n, MPI_BYTE, MPI_COMM_WORLD);
        for (int r = 0; rc == MPI_SUCCESS && r < size; r++)
            memcpy((char *)recv + (size_t)r * bytes + off, tmp + (size_t)r * n, n);
        free(tmp);
        if (rc != MPI_SUCCESS) return sv_fail("train: MPI_Allgather failed");
    }
    return 0;
#else
    return sv_fail("train: no MPI");
#endif
}

int sv_mpi_max(int v)
{
#ifdef SIRVDB_MPI
    if (joined) {
        int m = v;
        MPI_Allreduce(&v, &m, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
        return m;
    }
#endif
    return v;
}

void sv_mpi_finalize(void)
{
#ifdef SIRVDB_MPI
    if (joined) MPI_Finalize();
    joined = 0;
#endif
}
