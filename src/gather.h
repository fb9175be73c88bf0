// Gathering variable-length per-rank data on rank 0 (wall profiles, the
// cell graph of the cascade).
#pragma once

#include <dolfinx/common/MPI.h>

#include <mpi.h>
#include <vector>

namespace hopper
{
/// Concatenation, in rank order, of every rank's `local` on rank 0 (empty
/// elsewhere). Collective.
template <typename T>
std::vector<T> gather_on_root(MPI_Comm comm, const std::vector<T>& local)
{
  const int size = dolfinx::MPI::size(comm);
  const bool root = dolfinx::MPI::rank(comm) == 0;
  const int count = static_cast<int>(local.size());
  std::vector<int> counts(root ? size : 0), offsets(root ? size + 1 : 0, 0);
  MPI_Gather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, comm);
  for (int r = 0; root and r < size; ++r)
    offsets[r + 1] = offsets[r] + counts[r];
  std::vector<T> all(root ? offsets[size] : 0);
  MPI_Gatherv(local.data(), count, dolfinx::MPI::mpi_type<T>(), all.data(), counts.data(),
              offsets.data(), dolfinx::MPI::mpi_type<T>(), 0, comm);
  return all;
}
} // namespace hopper
