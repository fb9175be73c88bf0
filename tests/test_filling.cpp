// Filling: geometric layers, equilibrium at every step, the fixed point of
// the material laws (and that the lagged scheme is really different), and
// the stress history.
#include "filling.h"
#include "hopper_model.h"
#include "powder_laws.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace hopper;

namespace
{
Case filling_case(int layers, bool lagged)
{
  Case c = test::coarse_case1();
  c.filling.layers = layers;
  c.filling.lagged = lagged;
  c.filling.tolerance = 1e-3; // fixed here: the shipped case's tolerance may change
  c.solver.newton_rtol = 1e-10;
  return c;
}

struct Filled
{
  std::unique_ptr<HopperModel> model;
  std::vector<LayerRecord> records;
};

Filled fill(const Case& c)
{
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, c, "filling");
  Filled f{std::make_unique<HopperModel>(hm, c), {}};
  LinearSolver solver(MPI_COMM_WORLD, "fill_", test::direct_solver_options());
  f.records = test::fill(*f.model, solver, c).layers;
  return f;
}

/// max over cells of |ln a - ln b| for two DG0 fields.
double max_log_difference(const std::vector<double>& a, const std::vector<double>& b)
{
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    d = std::max(d, std::abs(std::log(a[i] / b[i])));
  return d;
}
} // namespace

TEST(Filling, LayersAreGeometricAndCoverTheHopper)
{
  Case c = filling_case(7, false);
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, c, "layers");
  HopperModel model(hm, c);
  const std::vector<int> layer = layer_of_cells(model, 7);
  const std::vector<double> y = model.cell_heights();
  const double dz = c.geometry.height() / 7;
  std::vector<int> count(7, 0);
  for (std::size_t i = 0; i < y.size(); ++i)
  {
    EXPECT_GE(y[i], layer[i] * dz - 1e-12);
    EXPECT_LE(y[i], (layer[i] + 1) * dz + 1e-12);
    ++count[layer[i]];
  }
  for (int k = 0; k < 7; ++k)
    EXPECT_GT(count[k], 0) << "layer " << k;
}

TEST(Filling, EveryStepBalancesItsWeight)
{
  const Filled f = fill(filling_case(4, false));
  ASSERT_EQ(f.records.size(), 4u);
  double previous_weight = 0;
  for (const LayerRecord& r : f.records)
  {
    EXPECT_LT(r.reactions.vertical_imbalance(), 1e-6) << "layer " << r.layer;
    EXPECT_GT(r.reactions.weight, previous_weight);
    EXPECT_TRUE(r.fixed_point_converged) << "layer " << r.layer;
    previous_weight = r.reactions.weight;
  }
  EXPECT_EQ(f.records.back().active_cells, f.model->mesh()->topology().index_map(2)->size_global());
}

TEST(Filling, FixedPointSatisfiesTheLawsAndLaggedDiffers)
{
  Case c = filling_case(4, false);
  Filled f = fill(c);
  const std::vector<double> rho(f.model->material().rho()->x()->array().begin(),
                                f.model->material().rho()->x()->array().end());
  // Re-solve with the converged properties: the laws evaluated on that
  // stress ask for a change within the tolerance.
  LinearSolver solver(MPI_COMM_WORLD, "fill_", test::direct_solver_options());
  ASSERT_TRUE(f.model->solve(solver, {1e-10, 50}).converged);
  f.model->update_stress();
  PowderLaws laws(*f.model, c.material, c.filling);
  const PropertyUpdate u = laws.update_properties("none", c.filling.tolerance);
  EXPECT_LE(u.change, c.filling.tolerance);
  EXPECT_EQ(u.unconverged, 0);
  // Densities really compacted (far beyond rho0 at the bottom).
  EXPECT_GT(*std::max_element(rho.begin(), rho.end()), 1.15 * c.material.rho0);

  // The source's lagged scheme ends elsewhere: by far more than the tolerance.
  const Filled lagged = fill(filling_case(4, true));
  const std::vector<double> rho_lagged(lagged.model->material().rho()->x()->array().begin(),
                                       lagged.model->material().rho()->x()->array().end());
  EXPECT_GT(max_log_difference(rho, rho_lagged), 10 * c.filling.tolerance);
  for (const LayerRecord& r : lagged.records)
    EXPECT_EQ(r.fixed_point_iterations, 1);
}

TEST(Filling, HistoryIsARunningMaximumAndGivesTheCohesion)
{
  Case c = filling_case(3, false);
  Filled f = fill(c);
  // The final stress's s1 never exceeds the history; the cohesion follows it.
  auto hist = f.model->material().s1_hist()->x()->array();
  auto coh = f.model->material().cohesion()->x()->array();
  auto S = f.model->stress()->x()->array();
  double max_hist = 0;
  for (std::size_t i = 0; i < hist.size(); ++i)
  {
    const double s_h = -S[4 * i], s_v = -S[4 * i + 3], tau = S[4 * i + 1];
    const double s1 = (s_h + s_v) / 2 + std::hypot((s_v - s_h) / 2, tau);
    EXPECT_GE(hist[i], s1 * (1 - 1e-12) - 1e-9);
    EXPECT_NEAR(coh[i], c.material.c0 + c.material.c1 * hist[i], 1e-9 * (1 + coh[i]));
    max_hist = std::max(max_hist, hist[i]);
  }
  // Weight of powder above the bottom is a few kPa: the history saw it.
  EXPECT_GT(max_hist, 2000.0);
}

// A NaN anywhere in the solve path is a numerical failure that must be seen:
// std::max would drop it from the fixed-point change, so the law update
// counts non-finite cells (and updates nothing), and Newton flags a non-finite residual (the
// opening then reports an error, not the "no equilibrium" outcome).
TEST(Filling, NaNInStressOrPropertiesIsDetected)
{
  Case c = filling_case(1, false);
  Filled f = fill(c);
  PowderLaws laws(*f.model, c.material, c.filling);
  f.model->update_stress();
  // (A NaN stress would be floored away by the laws' max(); a NaN property,
  // e.g. from a law edited in UFL, is what reaches the update.)
  const double rho_before = f.model->material().rho()->x()->array()[1];
  const double E_before = f.model->material().value(f.model->material().Ex(), 0);
  f.model->material().set_cell(0, std::nan(""), E_before);
  const PropertyUpdate u = laws.update_properties("aitken", c.filling.tolerance);
  int ranks = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  EXPECT_EQ(u.non_finite, ranks) << "a NaN property must be counted (one per rank)";
  EXPECT_EQ(f.model->material().rho()->x()->array()[1], rho_before) << "nothing is updated then";

  f.model->material().set_cell(0, rho_before, std::nan(""));
  LinearSolver solver(MPI_COMM_WORLD, "fill_", test::direct_solver_options());
  const NewtonReport r = f.model->solve(solver, {1e-10, 5});
  EXPECT_FALSE(r.converged);
  EXPECT_TRUE(r.non_finite) << r.message;
}

// Stress-test extremes that once failed (bench/stability.py): a very stiff
// Nitsche wall stalls at a round-off floor of the residual (accepted when the
// Newton correction is at round-off of u), and mu = 2 makes semismooth Newton
// cycle between stick and slip (cured by friction continuation). Both must
// fill and balance the weight.
TEST(Filling, StiffWallConvergesToRoundOff)
{
  Case c = filling_case(2, false);
  c.solver.newton_rtol = 1e-9;
  c.walls.gamma0 = 1e6;
  const Filled f = fill(c);
  for (const LayerRecord& r : f.records)
    EXPECT_LT(r.reactions.vertical_imbalance(), 1e-6) << "layer " << r.layer;
}

// (The stability sweep's mesh, 20 mm, one layer: direct Newton cycles at
// ||F|| ~ 5e-3 ||F(0)||. On the 40 mm test mesh with two layers continuation
// does not help either: the last step, mu 1.5 -> 2, cycles the same way; an
// open problem, see the issue notes.)
TEST(Filling, HighFrictionConvergesByContinuation)
{
  Case c = filling_case(1, false);
  c.mesh.size_bulk = 0.02;
  c.mesh.size_outlet = 0.005;
  c.mesh.size_transition = 0.005;
  c.solver.newton_rtol = 1e-9;
  c.walls.friction_angle = 63.43; // mu = 2
  const Filled f = fill(c);
  for (const LayerRecord& r : f.records)
    EXPECT_LT(r.reactions.vertical_imbalance(), 1e-6) << "layer " << r.layer;
}

// The stress-induced orthotropic closure (issue 14): with the clamp at 10 its
// plain iteration has divergent cells (docs/orthotropic_closure.md) and
// Aitken's single factor does not converge it; Anderson's multi-secant does,
// from fresh powder. Converged means the laws hold in every cell to the
// tolerance. (From other starting guesses it does not always converge, and
// converged states differ by up to 11 % in a cell's Ey: the closure is not
// well posed in its half-floored cells; docs/orthotropic_closure.md.)
TEST(Filling, AndersonConvergesTheOrthotropicClosureWhereAitkenDoesNot)
{
  auto orthotropic_case = [](const std::string& acceleration)
  {
    Case c = filling_case(1, false);
    c.filling.closure = "orthotropic";
    c.filling.max_anisotropy = 10;
    c.filling.tolerance = 1e-2;
    c.filling.max_iterations = 200;
    c.filling.acceleration = acceleration;
    return c;
  };
  const Filled aitken = fill(orthotropic_case("aitken"));
  EXPECT_FALSE(aitken.records.back().fixed_point_converged)
      << "if Aitken converges here now, the test no longer shows what Anderson adds";

  const Case c = orthotropic_case("anderson");
  Filled f = fill(c);
  const LayerRecord& r = f.records.back();
  ASSERT_TRUE(r.fixed_point_converged) << r.unconverged_cells << " cells still changing";
  EXPECT_GT(r.clamped_cells, 0) << "the clamp acts in a few cells (the transition corner)";

  // The laws on the converged state's stress: within the tolerance in every cell.
  LinearSolver solver(MPI_COMM_WORLD, "fill_", test::direct_solver_options());
  ASSERT_TRUE(f.model->solve(solver, test::newton(c)).converged);
  f.model->update_stress();
  PowderLaws laws(*f.model, c.material, c.filling);
  const PropertyUpdate u = laws.update_properties("none", c.filling.tolerance);
  EXPECT_LE(u.change, c.filling.tolerance);
  EXPECT_EQ(u.unconverged, 0);
}

// The stress-ratio closure (issue 14): sqrt(Ex Ey) from the density, Ey/Ex a
// bounded function of s_v/s_h. Its tangent is positive in every cell
// (scripts/closure_tangent.py), and its fixed point converges with plain
// Aitken: the laws hold in every cell, and two different starting guesses
// reach the same state.
TEST(Filling, StressRatioClosureConvergesToOneStateFromTwoStarts)
{
  Case c = filling_case(1, false);
  c.filling.closure = "stress_ratio";
  c.filling.max_anisotropy = 5;
  c.filling.tolerance = 1e-4;
  c.filling.max_iterations = 100;
  Filled f = fill(c);
  const LayerRecord& r = f.records.back();
  ASSERT_TRUE(r.fixed_point_converged) << r.unconverged_cells << " cells still changing";
  EXPECT_EQ(r.clamped_cells, 0) << "no clamp: the bound is a smooth saturation";

  // The laws on the converged state's stress hold in every cell.
  LinearSolver solver(MPI_COMM_WORLD, "fill_", test::direct_solver_options());
  ASSERT_TRUE(f.model->solve(solver, test::newton(c)).converged);
  f.model->update_stress();
  {
    PowderLaws laws(*f.model, c.material, c.filling);
    const PropertyUpdate u = laws.update_properties("none", c.filling.tolerance);
    EXPECT_LE(u.change, c.filling.tolerance);
    EXPECT_EQ(u.unconverged, 0);
  }
  const double gate = f.model->reactions().gate[1];
  auto copy = [](const auto& fn)
  { return std::vector<double>(fn->x()->array().begin(), fn->x()->array().end()); };
  const std::vector<double> Ex = copy(f.model->material().Ex());
  const std::vector<double> Ey = copy(f.model->material().Ey());
  double anisotropy = 0;
  for (std::size_t i = 0; i < Ex.size(); ++i)
    anisotropy = std::max(anisotropy, Ey[i] / Ex[i]);
  EXPECT_GT(anisotropy, 2.0) << "the closure is anisotropic";
  EXPECT_LT(anisotropy, c.filling.max_anisotropy);

  // Second and third starts: every cell isotropic at twice / half the
  // geometric mean of its converged moduli (ln 2 = 0.69 away).
  for (double factor : {2.0, 0.5})
  {
    MaterialState& m = f.model->material();
    for (std::int32_t cell : f.model->powder_cells())
    {
      const double E = factor * std::sqrt(m.value(m.Ex(), cell) * m.value(m.Ey(), cell));
      m.set_moduli(cell, E, E);
    }
    PowderLaws laws(*f.model, c.material, c.filling);
    bool converged = false;
    for (int it = 0; it < c.filling.max_iterations and !converged; ++it)
    {
      ASSERT_TRUE(f.model->solve(solver, test::newton(c)).converged);
      f.model->update_stress();
      converged = laws.update_properties("aitken", c.filling.tolerance).change
                  <= c.filling.tolerance;
    }
    ASSERT_TRUE(converged) << "start x " << factor;
    ASSERT_TRUE(f.model->solve(solver, test::newton(c)).converged);
    EXPECT_NEAR(f.model->reactions().gate[1], gate, 1e-3 * std::abs(gate)) << "start x " << factor;
    EXPECT_LT(max_log_difference(copy(f.model->material().Ex()), Ex), 1e-2) << "start x " << factor;
    EXPECT_LT(max_log_difference(copy(f.model->material().Ey()), Ey), 1e-2) << "start x " << factor;
  }
}
