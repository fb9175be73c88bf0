// Shared pieces of the tests: the case files of the repository, small
// meshes with the hopper's boundary tags, and MPI-summed integrals.
#pragma once

#include "case_config.h"
#include "hopper_mesh.h"
#include "filling.h"
#include "newton_solver.h"
#include "opening.h"

#include <dolfinx/fem/Form.h>
#include <filesystem>
#include <mpi.h>

namespace hopper::test
{

/// A file of the source tree, e.g. source("cases/case1.toml").
std::filesystem::path source(const std::string& relative);

/// A fresh, empty directory for this test (removed at the next call).
std::filesystem::path scratch_dir(MPI_Comm comm, const std::string& name);

/// Case 1 as shipped, on a coarse mesh so tests run in seconds.
Case coarse_case1();
/// coarse_case1 in plane strain with Mohr-Coulomb plasticity (theta 0),
/// 3 layers, a uniform cohesion c (c1 = 0), Newton to case 1's 1e-9.
Case coarse_plastic_case1(double c);

/// The case's hopper meshed by gmsh (collective on `comm`) into a fresh
/// scratch file `name`.msh; returns its path (read it on any comm).
std::filesystem::path hopper_msh(MPI_Comm comm, const Case& c, const std::string& name);
/// ... and read on `comm`: the one way the tests mesh a hopper.
HopperMesh hopper_mesh(MPI_Comm comm, const Case& c, const std::string& name);

/// The Newton settings of a case's [solver].
NewtonSettings newton(const Case& c);

/// Fill the model as the case says, with no output.
FillingResult fill(HopperModel& model, LinearSolver& solver, const Case& c);

/// Open the outlet of a filled model as the case says, with no output.
OpeningResult open(HopperModel& model, LinearSolver& solver, const Case& c,
                   const CellGraph& graph);

/// Skip a test that needs `ranks` MPI ranks when run on fewer.
#define REQUIRE_RANKS(ranks)                                                                  \
  do                                                                                          \
  {                                                                                           \
    int size_ = 1;                                                                            \
    MPI_Comm_size(MPI_COMM_WORLD, &size_);                                                    \
    if (size_ < (ranks))                                                                      \
      GTEST_SKIP() << "needs " << (ranks) << " MPI ranks (ctest runs it under mpirun)";       \
  } while (0)

/// A rectangular bin [0, W] x [0, H] of nx x ny squares cut in triangles:
/// bottom = OUTLET, left = SYMMETRY, right = WALL_STRAIGHT, top = TOP.
HopperMesh rectangle_bin(MPI_Comm comm, double W, double H, std::size_t nx,
                         std::size_t ny);

/// Cell stresses of a model (its update_stress: the DG0 cell stress, or the
/// cell mean of the material points), compression positive, with the
/// centroid heights; local cells.
struct CellStress
{
  std::vector<double> y, s_h, s_v;
};
CellStress cell_stress(HopperModel& model);

/// Integral of a functional over the whole mesh (sum over ranks).
double assemble_global(const dolfinx::fem::Form<T>& M);

/// Settings for the direct solver used by the tests.
std::vector<std::pair<std::string, std::string>> direct_solver_options();

} // namespace hopper::test
