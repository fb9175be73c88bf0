// Serial and parallel runs agree: ctest runs this suite on 2 ranks. Each
// rank also solves the whole hopper alone (COMM_SELF); the distributed
// solution must give the same reactions and the same displacement norms.
#include "collapse.h"
#include "filling.h"
#include "hopper_model.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace hopper;

namespace
{
struct Summary
{
  Reactions R;
  double u_norm2, u_max;
  std::int64_t dofs;
};

Summary solve(MPI_Comm comm, const Case& c, const std::filesystem::path& msh)
{
  HopperMesh hm = read_hopper_msh(comm, msh, true);
  HopperModel model(hm, c);
  LinearSolver solver(comm, "par_", test::direct_solver_options());
  const NewtonReport r = model.solve(solver, {1e-12, 5});
  EXPECT_TRUE(r.converged) << r.message;
  Summary s{model.reactions(), 0, 0, model.num_dofs_global()};
  // Norms over owned dofs: independent of the dof numbering.
  auto u = model.displacement()->x();
  const std::int32_t owned = u->map()->size_local() * u->bs();
  double sq = 0, mx = 0;
  for (std::int32_t i = 0; i < owned; ++i)
  {
    sq += u->array()[i] * u->array()[i];
    mx = std::max(mx, std::abs(u->array()[i]));
  }
  MPI_Allreduce(MPI_IN_PLACE, &sq, 1, MPI_DOUBLE, MPI_SUM, comm);
  MPI_Allreduce(MPI_IN_PLACE, &mx, 1, MPI_DOUBLE, MPI_MAX, comm);
  s.u_norm2 = std::sqrt(sq);
  s.u_max = mx;
  return s;
}
} // namespace

class Parallel : public ::testing::TestWithParam<WallCondition>
{
};

TEST_P(Parallel, DistributedSolveMatchesSerial)
{
  REQUIRE_RANKS(2);
  Case c = test::coarse_case1();
  c.walls.condition = GetParam();
  const auto msh = test::hopper_msh(MPI_COMM_WORLD, c, "parallel");

  const Summary dist = solve(MPI_COMM_WORLD, c, msh);
  const Summary serial = solve(MPI_COMM_SELF, c, msh);
  EXPECT_EQ(dist.dofs, serial.dofs);
  const double W = serial.R.weight;
  EXPECT_NEAR(dist.R.weight, W, 1e-12 * W);
  for (int k = 0; k < 2; ++k)
  {
    EXPECT_NEAR(dist.R.gate[k], serial.R.gate[k], 1e-8 * W);
    EXPECT_NEAR(dist.R.wall_straight[k], serial.R.wall_straight[k], 1e-8 * W);
    EXPECT_NEAR(dist.R.wall_converging[k], serial.R.wall_converging[k], 1e-8 * W);
    EXPECT_NEAR(dist.R.wall_fixed[k], serial.R.wall_fixed[k], 1e-8 * W);
    EXPECT_NEAR(dist.R.symmetry[k], serial.R.symmetry[k], 1e-8 * W);
  }
  EXPECT_NEAR(dist.u_norm2, serial.u_norm2, 1e-9 * serial.u_norm2);
  EXPECT_NEAR(dist.u_max, serial.u_max, 1e-9 * serial.u_max);
}

INSTANTIATE_TEST_SUITE_P(Walls, Parallel,
                         ::testing::Values(WallCondition::fixed, WallCondition::slip),
                         [](const auto& info) { return to_string(info.param); });

namespace
{
struct FillSummary
{
  std::vector<int> fixed_point_iterations;
  Reactions R;
  double rho_max, s1_hist_sum;
  double yielded_fraction = 0; // plasticity only
};

FillSummary fill_on(MPI_Comm comm, const Case& c, const std::filesystem::path& msh)
{
  HopperMesh hm = read_hopper_msh(comm, msh, true);
  HopperModel model(hm, c);
  LinearSolver solver(comm, "pfill_", test::direct_solver_options());
  const auto records = test::fill(model, solver, c).layers;
  FillSummary s;
  for (const auto& r : records)
    s.fixed_point_iterations.push_back(r.fixed_point_iterations);
  s.R = records.back().reactions;
  if (model.plastic())
    s.yielded_fraction = records.back().yielded_fraction;
  // Owned cells only: DG0 arrays hold no ghosts with GhostMode::none.
  auto rho = model.material().rho()->x()->array();
  auto h = model.material().s1_hist()->x()->array();
  const std::int32_t owned = model.cell_space()->dofmap()->index_map->size_local();
  double rmax = 0, hsum = 0;
  for (std::int32_t i = 0; i < owned; ++i)
  {
    rmax = std::max(rmax, rho[i]);
    hsum += h[i];
  }
  MPI_Allreduce(MPI_IN_PLACE, &rmax, 1, MPI_DOUBLE, MPI_MAX, comm);
  MPI_Allreduce(MPI_IN_PLACE, &hsum, 1, MPI_DOUBLE, MPI_SUM, comm);
  s.rho_max = rmax;
  s.s1_hist_sum = hsum;
  return s;
}

/// A fill on 2 ranks against the same fill on 1: the same fixed point, the
/// same supports, the same material state.
void expect_same_filling(const Case& c, const std::string& name)
{
  const auto msh = test::hopper_msh(MPI_COMM_WORLD, c, name);
  const FillSummary dist = fill_on(MPI_COMM_WORLD, c, msh);
  const FillSummary serial = fill_on(MPI_COMM_SELF, c, msh);
  EXPECT_EQ(dist.fixed_point_iterations, serial.fixed_point_iterations);
  const double W = serial.R.weight;
  EXPECT_NEAR(dist.R.weight, W, 1e-9 * W);
  for (int k = 0; k < 2; ++k)
  {
    EXPECT_NEAR(dist.R.gate[k], serial.R.gate[k], 1e-7 * W);
    EXPECT_NEAR(dist.R.wall_straight[k], serial.R.wall_straight[k], 1e-7 * W);
    EXPECT_NEAR(dist.R.wall_converging[k], serial.R.wall_converging[k], 1e-7 * W);
  }
  EXPECT_NEAR(dist.rho_max, serial.rho_max, 1e-9 * serial.rho_max);
  EXPECT_NEAR(dist.s1_hist_sum, serial.s1_hist_sum, 1e-8 * serial.s1_hist_sum);
  EXPECT_DOUBLE_EQ(dist.yielded_fraction, serial.yielded_fraction); // 0 when elastic
  if (c.model.plastic())
    EXPECT_GT(serial.yielded_fraction, 0.0);
}
} // namespace

TEST(ParallelFilling, DistributedFillingMatchesSerial)
{
  REQUIRE_RANKS(2);
  Case c = test::coarse_case1();
  c.filling.layers = 3;
  expect_same_filling(c, "parallel_filling");
}

TEST(ParallelFilling, DistributedAndersonOrthotropicFillingMatchesSerial)
{
  // Anderson's least-squares problem is assembled from dot products over the
  // ranks' cells: the same iterates on 1 and 2 ranks (issue 14), at the
  // default clamp. (At max_anisotropy 10 they are not: 120 iterations
  // serial, not converged in 200 on 2 ranks; the round-off of the sums
  // decides, docs/orthotropic_closure.md.)
  REQUIRE_RANKS(2);
  Case c = test::coarse_case1();
  c.filling.layers = 1;
  c.filling.closure = "orthotropic";
  c.filling.max_anisotropy = 5;
  c.filling.max_iterations = 200;
  c.filling.acceleration = "anderson";
  expect_same_filling(c, "parallel_anderson");
}

TEST(ParallelFilling, DistributedStressRatioFillingMatchesSerial)
{
  // The well-posed anisotropic closure (issue 14), 3 layers, plain Aitken.
  REQUIRE_RANKS(2);
  Case c = test::coarse_case1();
  c.filling.layers = 3;
  c.filling.closure = "stress_ratio";
  c.filling.tolerance = 1e-4;
  expect_same_filling(c, "parallel_stress_ratio");
}

TEST(ParallelFilling, DistributedPlasticFillingMatchesSerial)
{
  // The elastoplastic fill (material points per rank, their coefficients on
  // each rank's cells): also the same material points yield.
  REQUIRE_RANKS(2);
  Case c = test::coarse_case1();
  c.filling.layers = 3;
  c.model.formulation = "plane_strain";
  c.model.material = "mohr_coulomb";
  c.walls.theta = 0;
  c.opening.enabled = false;
  expect_same_filling(c, "parallel_plastic_filling");
}

// The static limit (src/plasticity/static_limit.h) of a filled shallow bin
// with the gate open: its cone program's points, wall points, dot products
// and factorisation spread over the ranks give the same F, the same
// bracket and the same non-dilating wall's F as on one (measured equal to
// 1e-15).
TEST(ParallelFilling, StaticLimitOfTheFilledBinMatchesSerial)
{
  REQUIRE_RANKS(2);
  Case c = test::coarse_plastic_case1(250.0);
  c.model.degree = 2;
  c.geometry.height_straight = 0.05;
  c.filling.layers = 3;
  c.material.dilatancy_angle = std::floor(c.material.friction_angle_deg() * 1e4) / 1e4;
  const auto msh = test::hopper_msh(MPI_COMM_WORLD, c, "parallel_static_limit");
  auto limit_on = [&](MPI_Comm comm)
  {
    HopperModel model(read_hopper_msh(comm, msh, true), c);
    LinearSolver solver(comm, "plimit_", test::direct_solver_options());
    test::fill(model, solver, c);
    model.set_gate_closed(false);
    return static_limit_check(model);
  };
  const StaticLimitCheck dist = limit_on(MPI_COMM_WORLD), serial = limit_on(MPI_COMM_SELF);
  ASSERT_TRUE(serial.computed) << serial.note;
  ASSERT_TRUE(dist.computed) << dist.note;
  ASSERT_TRUE(serial.bracket());
  EXPECT_NEAR(dist.F, serial.F, 1e-6 * serial.F);
  EXPECT_NEAR(dist.F_lower, serial.F_lower, 1e-6 * serial.F);
  EXPECT_LT(serial.F_lower, serial.F);
  // The non-dilating wall's fixed point: its wall points' normal tractions
  // stay on their ranks, so the same steps and the same F.
  ASSERT_TRUE(serial.wall_converged());
  EXPECT_EQ(dist.wall_steps, serial.wall_steps);
  EXPECT_NEAR(dist.F_wall, serial.F_wall, 1e-6 * serial.F);
}
