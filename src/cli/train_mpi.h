/* Data-parallel training across processes: `mpirun -np N sirvdb train ...` (Debian's
 * OpenMPI). Every rank trains its own crops of a step; their gradients are exchanged and
 * summed by every rank in the same fixed order (crop slot order), so all ranks apply the
 * same update and a run on N ranks equals one rank with the same --batch, bit for bit.
 * Built without MPI (SIRVDB_MPI undefined) it is one rank, and a launch under mpirun is
 * refused with a message rather than N processes overwriting each other's files. */
#ifndef SIRVDB_TRAIN_MPI_H
#define SIRVDB_TRAIN_MPI_H

#include <stddef.h>

/* Joins the MPI job when launched by mpirun (its environment tells), else one rank.
 * Returns 0, or -1 (a launch under mpirun by a build without MPI). */
int sv_mpi_init(int *argc, char ***argv);

/* This process's rank (0: the one that writes files and prints) and the number of ranks. */
int sv_mpi_rank(void);
int sv_mpi_size(void);

/* Every rank's bytes bytes of send, in rank order, into recv (size() x bytes).
 * Returns 0 or -1. */
int sv_mpi_allgather(const void *send, size_t bytes, void *recv);

/* The largest of every rank's v (every rank must call it at the same point). */
int sv_mpi_max(int v);

/* Leaves the MPI job (nothing for one rank). */
void sv_mpi_finalize(void);

#endif
