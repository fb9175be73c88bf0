// Elastoplastic FE (src/plasticity/plastic_problem.h, limit_analysis.h):
// published limit loads, each on a mesh the test builds itself. Each fails if
// the plasticity is wrong (a wrong yield surface, return or tangent moves the
// limit load or breaks Newton's convergence).
//   Prandtl (1920): smooth strip footing on weightless Tresca soil,
//     q_u = (2 + pi) c;
//   vertical cut in undrained clay: gamma H_c / c = 3.78 (bounds 3.77-3.79,
//     Sloan 2013);
//   Griffiths & Lane (1999): 2:1 slope, phi = 20 deg, c/(gamma H) = 0.05,
//     psi = 0, no foundation layer: F = 1.4 by strength reduction; and the
//     same with psi = phi (upper bounds ~1.38-1.40);
//   the elastic limit: huge cohesion = the UFL plane-strain elastic solve.
// The convergence study (finer meshes, P1 and P2) is plasticity_bench.
#include "plasticity/limit_analysis.h"

#include <dolfinx/mesh/utils.h>
#include <gtest/gtest.h>
#include <xtensor/xview.hpp>

#include <cmath>
#include <cstdio>

using namespace hopper::plasticity;

namespace
{
constexpr double kPrandtl = 2 + M_PI;

std::string history(const std::vector<double>& r)
{
  std::string s;
  for (double x : r)
  {
    char b[32];
    std::snprintf(b, sizeof b, " %.2e", x);
    s += b;
  }
  return s;
}
} // namespace

class ElasticLimit : public ::testing::TestWithParam<int>
{
};

// Huge cohesion: no point yields, Newton converges in one step, and the
// displacement equals the elastic solve with the stiffness written in UFL
// (forms Jel), to round-off.
TEST_P(ElasticLimit, HugeCohesionEqualsElasticPlaneStrain)
{
  const int degree = GetParam();
  auto mesh = cut_mesh(MPI_COMM_WORLD, 2.0, 1.0, 12, 6, 1.0);
  PlasticProblem P(mesh, degree, Elastic{1000, 0.3}, MohrCoulomb::from_degrees(1e12, 30, 10));
  auto V = P.V();
  auto facets = dolfinx::mesh::locate_entities_boundary(
      *mesh, 1, [](auto&& x) -> xt::xtensor<bool, 1> { return xt::abs(xt::row(x, 1)) < 1e-9; });
  auto dofs = dolfinx::fem::locate_dofs_topological(*V, 1, facets);
  P.set_bcs({std::make_shared<const dolfinx::fem::DirichletBC<double>>(
      std::vector<double>{0.0, 0.0}, dofs, V)});
  P.set_unit_weight(3.0);
  hopper::LinearSolver solver(MPI_COMM_WORLD, "el_",
                              {{"ksp_type", "preonly"}, {"pc_type", "lu"},
                               {"pc_factor_mat_solver_type", "mumps"}});
  const StepReport rep = P.solve(solver, StepSettings{});
  ASSERT_TRUE(rep.converged) << rep.message;
  EXPECT_LE(rep.iterations, 1) << history(rep.residuals);
  EXPECT_EQ(rep.plastic_fraction, 0.0);
  P.commit();
  auto uel = P.solve_elastic(solver);
  double diff = 0, umax = 0;
  auto a = P.u()->x()->array();
  auto b = uel->x()->array();
  for (std::size_t i = 0; i < a.size(); ++i)
  {
    diff = std::max(diff, std::abs(a[i] - b[i]));
    umax = std::max(umax, std::abs(b[i]));
  }
  EXPECT_GT(umax, 1e-4);
  EXPECT_LT(diff / umax, 1e-10);
  // sigma_zz = nu (sigma_xx + sigma_yy) in elastic plane strain.
  const auto& s = P.stress();
  for (std::size_t p = 0; p < P.num_points(); ++p)
    ASSERT_NEAR(s[4 * p + 2], 0.3 * (s[4 * p] + s[4 * p + 1]), 1e-9 * 3.0);
}
INSTANTIATE_TEST_SUITE_P(P1P2, ElasticLimit, ::testing::Values(1, 2));

// Prandtl: P2 within 3 % of (2 + pi) c on the graded test mesh, on a
// plateau (no hardening left), Newton converging quadratically at the end.
TEST(PlasticBenchmark, PrandtlFootingP2)
{
  const FootingResult r = prandtl_footing(2, 2);
  std::cout << "P2 level 2: q/c = " << r.q_over_c << " (" << 100 * (r.q_over_c / kPrandtl - 1)
            << " %), " << r.cells << " cells, " << r.newton_iterations << " Newton it, max "
            << r.max_newton << ", " << r.seconds << " s; last step:"
            << history(r.residual_history) << "\n";
  EXPECT_NEAR(r.q_over_c / kPrandtl, 1.0, 0.03);
  EXPECT_NEAR(r.q_over_c_before / r.q_over_c, 1.0, 0.01);
  // Quadratic convergence: the last two residuals (relative) of a plastic step.
  const auto& h = r.residual_history;
  ASSERT_GE(h.size(), 3u);
  EXPECT_LT(h.back(), 1e-8);
  // The last residual above 1e-10 (relative) is followed by one of at most
  // max(1e3 r^2, 1e-12): quadratic, or round-off.
  std::size_t k = h.size() - 2;
  while (k > 0 and h[k] < 1e-10)
    --k;
  EXPECT_LE(h[k + 1], std::max(1e3 * h[k] * h[k], 1e-12)) << history(h);
  EXPECT_LE(r.max_newton, 30);
}

// P1 triangles lock under isochoric plastic flow: the same mesh over-estimates.
TEST(PlasticBenchmark, PrandtlFootingP1Locks)
{
  const FootingResult p1 = prandtl_footing(1, 2);
  std::cout << "P1 level 2: q/c = " << p1.q_over_c << " (" << 100 * (p1.q_over_c / kPrandtl - 1)
            << " %)\n";
  EXPECT_GT(p1.q_over_c, 1.05 * kPrandtl);
}

// Vertical cut (Tresca, gravity factor): gamma H_c / c = 3.78 within 5 %.
TEST(PlasticBenchmark, VerticalCutP2)
{
  const CollapseResult r = vertical_cut(2, 2);
  std::cout << "P2 level 2: N = " << r.value() << " in [" << r.lo << ", " << r.hi << "], "
            << r.steps << " solves, " << r.seconds << " s\n";
  for (const auto& l : r.log)
    std::cout << "  " << l << "\n";
  EXPECT_NEAR(r.value() / 3.78, 1.0, 0.05);
  EXPECT_LE(r.hi - r.lo, 0.01 * r.lo);
  EXPECT_EQ(r.unclassified, 0);
}

// Griffiths & Lane slope by strength reduction: F = 1.4 within 5 %
// (psi = 0, level 2: 1.394; finer meshes give 1.35, see
// bench/results/plasticity_benchmarks.md). The final bracket must be a
// confirmed mechanism: hi re-tested from the final lo (a 0.5 % strength
// step) does not converge and the displacements run away. (Newton failures
// on the way, rescued by half steps or by that re-test, are reported.)
TEST(PlasticBenchmark, SlopeStrengthReductionP2)
{
  const CollapseResult r = slope_factor_of_safety(2, 2);
  std::cout << "P2 level 2: F = " << r.value() << " in [" << r.lo << ", " << r.hi << "], "
            << r.steps << " solves, " << r.unclassified << " unclassified, "
            << r.false_brackets << " false brackets, " << r.seconds << " s\n";
  for (const auto& l : r.log)
    std::cout << "  " << l << "\n";
  EXPECT_NEAR(r.value() / 1.4, 1.0, 0.05);
  EXPECT_LE(r.hi - r.lo, 0.01 * r.lo);
  EXPECT_TRUE(r.confirmed);
}

// The same slope with associated flow (psi = phi, both reduced): F
// decreases monotonically with refinement (1.459, 1.416, 1.403, 1.391 on
// levels 1-4) towards the upper-bound range 1.38-1.40; level 2 within 3 %
// of 1.40, and Newton without any unclassified failure.
TEST(PlasticBenchmark, SlopeStrengthReductionAssociatedP2)
{
  const CollapseResult r = slope_factor_of_safety(2, 2, false, true);
  std::cout << "P2 level 2, psi = phi: F = " << r.value() << " in [" << r.lo << ", " << r.hi
            << "], " << r.steps << " solves, " << r.seconds << " s\n";
  for (const auto& l : r.log)
    std::cout << "  " << l << "\n";
  EXPECT_NEAR(r.value() / 1.4, 1.0, 0.03);
  EXPECT_LE(r.hi - r.lo, 0.01 * r.lo);
  EXPECT_TRUE(r.confirmed);
  EXPECT_EQ(r.unclassified, 0);
}

// The discrete static limit (static_limit.h: a cone program on the same P2
// space and points, no load steps) against the associated search on the
// same mesh. Every converged state of the search is a plastically
// admissible equilibrium, so the static limit is at least the search's lo
// (the lower-bound theorem for the finite system); the search's hi is where
// Newton found none, so the two must meet there, up to the secant's
// tolerance. Measured: 1.4207 in [1.4187, 1.4250], 7 cone programs.
TEST(PlasticBenchmark, SlopeStaticLimitLiesInTheSearchBracket)
{
  const CollapseResult search = slope_factor_of_safety(2, 2, false, true);
  const StrengthReductionResult limit = slope_static_limit(2, 2);
  std::cout << "P2 level 2, psi = phi: search [" << search.lo << ", " << search.hi
            << "] in " << search.seconds << " s; static limit " << limit.F << " ("
            << limit.programs << " cone programs, " << limit.iterations
            << " interior-point iterations, " << limit.seconds << " s)\n";
  ASSERT_TRUE(limit.converged);
  EXPECT_GE(limit.F, search.lo * (1 - 1e-4));
  EXPECT_LE(limit.F, search.hi * (1 + 1e-3));
  EXPECT_NEAR(limit.F / 1.4, 1.0, 0.03);
  EXPECT_LE(limit.programs, 10);
}

// The secant's programs after the first start warm (static_limit.h): at
// the F they found, a cold program must give the same lambda = 1, and a
// secant started at that F must stop there: in one program where that
// cold lambda is within the secant's tolerance, else in two.
TEST(PlasticBenchmark, SlopeStaticLimitFromAWarmStartMatchesTheColdStart)
{
  slope_static_limit(2, 1, false,
                     [](StaticLimit& limit, const StrengthReductionResult& r)
                     {
                       ASSERT_TRUE(r.converged);
                       ASSERT_GT(r.programs, 2);
                       const ConeProgramResult cold = limit.load_factor(r.F);
                       ASSERT_TRUE(cold.optimal) << cold.message;
                       EXPECT_NEAR(cold.lambda, 1.0, 2e-4);
                       const StrengthReductionResult again
                           = limit.factor_of_safety(1e-4, {}, r.F);
                       ASSERT_TRUE(again.converged);
                       EXPECT_EQ(again.programs, std::abs(cold.lambda - 1) < 1e-4 ? 1 : 2);
                       EXPECT_NEAR(again.F / r.F, 1.0, 2e-4);
                     });
}

// The static limit converges with the mesh from above, towards the
// published 1.38-1.40 (P2: 1.4616, 1.4207, 1.4066 on levels 1-3).
TEST(PlasticBenchmark, SlopeStaticLimitDecreasesWithTheMesh)
{
  const double F1 = slope_static_limit(2, 1).F, F2 = slope_static_limit(2, 2).F;
  EXPECT_GT(F1, F2 * 1.01);
  EXPECT_GT(F2, 1.38);
  EXPECT_LT(F1 / F2, 1.05);
}

// The rounded apex (MohrCoulomb::apex_rounding) on the same associated
// slope: the slope fails in shear under compression, far from the apex, so
// rounding it (eps 0.2) must leave F where the sharp surface has it (and
// not above: the rounded surface is inside the sharp one).
TEST(PlasticBenchmark, SlopeWithTheApexRoundedKeepsItsFactorOfSafety)
{
  const CollapseResult sharp = slope_factor_of_safety(2, 2, false, true);
  const CollapseResult rounded = slope_factor_of_safety(2, 2, false, true, 0.2);
  std::cout << "sharp F in [" << sharp.lo << ", " << sharp.hi << "], " << sharp.steps
            << " solves, " << sharp.newton_iterations << " Newton iterations; rounded in ["
            << rounded.lo << ", " << rounded.hi << "], " << rounded.steps << " solves, "
            << rounded.newton_iterations << "\n";
  EXPECT_TRUE(rounded.confirmed);
  EXPECT_LE(rounded.lo, sharp.hi);
  EXPECT_NEAR(rounded.value() / sharp.value(), 1.0, 0.01);
}
