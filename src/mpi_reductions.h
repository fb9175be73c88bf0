// Reductions of one number over the ranks of a communicator (collective).
#pragma once

#include <mpi.h>

namespace hopper
{
inline double reduce_over_ranks(MPI_Comm comm, double x, MPI_Op op)
{
  double y = 0;
  MPI_Allreduce(&x, &y, 1, MPI_DOUBLE, op, comm);
  return y;
}
inline double sum_over_ranks(MPI_Comm comm, double x) { return reduce_over_ranks(comm, x, MPI_SUM); }
inline double max_over_ranks(MPI_Comm comm, double x) { return reduce_over_ranks(comm, x, MPI_MAX); }
inline double min_over_ranks(MPI_Comm comm, double x) { return reduce_over_ranks(comm, x, MPI_MIN); }
} // namespace hopper
