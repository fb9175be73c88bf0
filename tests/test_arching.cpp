// Arching by collapse analysis against arch theory (bench/arching.py is the
// full benchmark; these are its quick cases): a uniform-cohesion powder in
// a shallow bin, where Jenike's assumption that the arch carries little
// more than its own weight holds.
#include "arch_reference.h"
#include "collapse.h"
#include "critical_outlet.h"
#include "flow_consolidation.h"
#include "powder_laws.h"
#include "tags.h"
#include "test_support.h"

#include <dolfinx/mesh/utils.h>
#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

using namespace hopper;
using ::testing::HasSubstr;
using ::testing::Not;

namespace
{
/// Case 1 (coarse mesh), P2, plane strain, Mohr-Coulomb with psi = phi, a
/// uniform cohesion c (c1 = 0), a 0.05 m straight section, 3 layers.
Case shallow_bin(double c, double E_factor = 1.0)
{
  Case cs = test::coarse_plastic_case1(c);
  cs.model.degree = 2;
  cs.geometry.height_straight = 0.05;
  cs.material.dilatancy_angle = std::floor(cs.material.friction_angle_deg() * 1e4) / 1e4;
  cs.material.modulus_a *= E_factor;
  cs.material.E0 *= E_factor;
  cs.opening.enabled = true;
  cs.opening.model = "collapse";
  return cs;
}

struct Opened
{
  CollapseAnalysis collapse;
  ArchReference arch;
};

/// The filled state of a model (its material points, displacement and
/// powder), to analyse the same filled hopper more than once.
struct FilledSnapshot
{
  explicit FilledSnapshot(HopperModel& model)
      : points(model.points().committed()),
        u(model.displacement()->x()->array().begin(), model.displacement()->x()->array().end()),
        powder(model.active_cells())
  {
  }
  /// Back to it, with the gate closed.
  void restore(HopperModel& model) const
  {
    model.points().restore(points);
    auto x = model.displacement()->x()->mutable_array();
    std::copy(u.begin(), u.end(), x.begin());
    model.set_gate_closed(true);
    model.set_active_cells(powder);
    model.refresh_state();
  }
  plasticity::MaterialPoints::Committed points;
  std::vector<double> u;
  std::vector<std::int32_t> powder;
};

/// The area of the active cells (all ranks), and of what fell in the rounds.
double active_area(const HopperModel& model)
{
  double a = 0;
  const std::int32_t owned = model.mesh()->topology().index_map(2)->size_local();
  for (std::int32_t cell : model.active_cells())
    if (cell < owned)
      a += cell_shape(*model.mesh(), cell).area;
  MPI_Allreduce(MPI_IN_PLACE, &a, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  return a;
}
double fallen_area(const CollapseAnalysis& A)
{
  double a = 0;
  for (const CollapseRound& r : A.rounds_before)
    a += r.fallen_area;
  return a;
}

Opened open_at(Case cs, double B, const CollapseSettings& settings = {})
{
  cs.geometry.outlet_width = B;
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, cs, "arching");
  LinearSolver solver(MPI_COMM_WORLD, "ar_", test::direct_solver_options());
  HopperModel model(hm, cs);
  test::fill(model, solver, cs);
  Opened o;
  o.arch = arch_over_outlet(model, cs);
  o.collapse = collapse_outlet(model, solver, test::newton(cs), cs.geometry, settings);
  return o;
}
} // namespace

TEST(Arching, ArchTheoryOverTheOutletUsesTheFilledCohesionAndDensity)
{
  // Uniform cohesion: the region's mean c is c; sigma_c and B_arch follow
  // the closed form with the region's density and H(alpha) of the geometry.
  const Case cs = shallow_bin(250.0);
  const Opened o = open_at(cs, 0.12);
  const ArchReference& a = o.arch;
  EXPECT_NEAR(a.cohesion, 250.0, 1e-9);
  const double phi = std::atan(cs.material.m);
  EXPECT_NEAR(a.sigma_c, 2 * 250.0 * std::cos(phi) / (1 - std::sin(phi)), 1e-9);
  EXPECT_GE(a.density, cs.material.rho0);
  EXPECT_NEAR(a.H, 1 + a.half_angle_deg / 180, 1e-12);
  EXPECT_NEAR(a.B_arch, a.H * a.sigma_c / (a.density * cs.model.gravity), 1e-12);
  EXPECT_NEAR(a.width_ratio, 0.12 / a.B_arch, 1e-12);
  // The region is the quarter-disc-like box |x| <= B/2, y <= B/2 (half model).
  EXPECT_GT(a.area, 0.3 * 0.06 * 0.06);
  EXPECT_LE(a.area, 0.06 * 0.06 * 1.0001);
  // The cut-off is the apex c cot(phi) (the default): only isotropic
  // tension reaches it, and nothing of the arch tears.
  ASSERT_TRUE(o.collapse.stands);
  ASSERT_FALSE(o.collapse.tension_cutoff_fraction.empty());
  EXPECT_EQ(o.collapse.cells_at_cutoff, 0);
}

TEST(Arching, ShallowBinCriticalWidthAgreesWithJenikesSelfWeightArch)
{
  // bench/arching.py, shallow series, c = 250 Pa, mesh M1: F(B) = 1 by
  // regula falsi against B_arch = H sigma_c / (rho g) at the critical
  // width. Issue 13 asks for a ratio within [0.5, 2]; measured 0.78 on all
  // three meshes (151 / 149 mm for 193 mm).
  const Case cs = shallow_bin(250.0);
  const auto dir = test::scratch_dir(MPI_COMM_WORLD, "arching_critical");
  const nlohmann::json r = critical_outlet(MPI_COMM_WORLD, cs, {0.06, 0.32, 0.006}, dir);
  ASSERT_TRUE(r["bracketed"].get<bool>()) << r.dump(1);
  const double B = r["critical_width"].get<double>();
  const nlohmann::json* nearest = nullptr;
  for (const auto& t : r["trials"])
    if (!nearest or std::abs(t["outlet_width"].get<double>() - B)
                        < std::abs((*nearest)["outlet_width"].get<double>() - B))
      nearest = &t;
  const double B_arch = (*nearest)["arch_theory"]["B_arch"].get<double>();
  EXPECT_GT(B / B_arch, 0.5);
  EXPECT_LT(B / B_arch, 2.0);
  EXPECT_LT(r["trials"].size(), 10u);
}

TEST(Arching, FactorOfSafetyDoesNotDependOnTheModulus)
{
  // A limit load does not depend on E: the modulus laws x 10 change F by
  // less than the search's bracket plus a little of the path (associated
  // flow: the limit is unique).
  const Opened soft = open_at(shallow_bin(250.0), 0.12);
  const Opened stiff = open_at(shallow_bin(250.0, 10.0), 0.12);
  ASSERT_TRUE(soft.collapse.determined());
  ASSERT_TRUE(stiff.collapse.determined());
  EXPECT_NEAR(stiff.collapse.factor_of_safety() / soft.collapse.factor_of_safety(), 1.0, 0.02);
  EXPECT_TRUE(soft.collapse.stands); // 0.12 m < B_crit 0.15 m
}

TEST(Arching, WideOutletCollapsesInALocalMechanismOverTheOutlet)
{
  // 0.25 m is past the critical width (0.15 m): F < 1, and the mechanism
  // is a dome over the outlet, not the whole content.
  const Opened o = open_at(shallow_bin(250.0), 0.25);
  ASSERT_TRUE(o.collapse.verdict_determined());
  EXPECT_FALSE(o.collapse.stands);
  const Mechanism& m = o.collapse.mechanism;
  ASSERT_TRUE(m.found);
  EXPECT_GT(m.height, 0.02);
  EXPECT_GT(m.width_at_outlet, 0.1);
  const CollapseVerdict v = collapse_verdict(o.collapse);
  EXPECT_NE(v.outcome, "arching");
  EXPECT_NE(v.outcome, "undetermined");
}

// The static limit (src/plasticity/static_limit.h) beside the search, and
// in place of it ([opening] search = "static_limit"): with the case's
// non-dilating Coulomb walls the search's F lies inside the static bracket
// [adhesion alone, friction], and the wall's own F (the fixed point on its
// normal traction) is the search's; the static limit alone then decides
// the verdict, the same as the search's, and its mechanism (the program's
// dual) is the same kind: a dome over the outlet at 0.25 m, nothing moving
// the whole content; at 0.08 m it stands.
TEST(Arching, TheStaticLimitBracketsTheSearchAndDecidesTheSameVerdict)
{
  for (double B : {0.25, 0.08})
  {
    const Opened newton = open_at(shallow_bin(250.0), B);
    const StaticLimitCheck& sl = newton.collapse.static_limit;
    ASSERT_TRUE(sl.computed) << sl.note;
    ASSERT_TRUE(sl.bracket());
    std::cout << "B = " << B << ": search [" << newton.collapse.F_lo << ", "
              << newton.collapse.F_hi << "], static limit [" << sl.F_lower << ", " << sl.F
              << "], the non-dilating wall's fixed point " << sl.F_wall << " ("
              << sl.programs << " cone programs, " << sl.seconds << " s)\n";
    // (The Newton search's own F: within 3 % of the static limit and on its
    // side of 1, nothing overrules it.)
    ASSERT_EQ(newton.collapse.overruled, "");
    EXPECT_GE(newton.collapse.search.lo, sl.F_lower * (1 - 1e-3));
    EXPECT_LE(newton.collapse.search.lo, sl.F * (1 + 1e-3));
    // The non-dilating wall's own F, by the fixed point on its normal
    // traction: inside the bracket, and the Newton search's F (the same
    // wall law, by load steps) to 0.5 %, where the bracket is 10-14 % wide.
    // (Measured: 0.6980 in the search's [0.6973, 0.6992] at 0.25 m; 1.5706
    // against [1.5625, 1.5703] at 0.08 m.)
    ASSERT_TRUE(sl.wall_converged());
    EXPECT_TRUE(sl.wall_immaterial());
    EXPECT_GE(sl.F_wall, sl.F_lower);
    EXPECT_LE(sl.F_wall, sl.F);
    EXPECT_NEAR(sl.F_wall, newton.collapse.factor_of_safety(),
                5e-3 * newton.collapse.factor_of_safety());

    CollapseSettings by_limit;
    by_limit.search_by_static_limit = true;
    const Opened fast = open_at(shallow_bin(250.0), B, by_limit);
    ASSERT_TRUE(fast.collapse.by_static_limit);
    EXPECT_NEAR(fast.collapse.F_hi, sl.F_wall, 1e-6 * sl.F);
    EXPECT_NEAR(fast.collapse.F_lo, sl.F_wall, 1e-6 * sl.F);
    EXPECT_EQ(fast.collapse.stands, newton.collapse.stands);
    EXPECT_EQ(collapse_verdict(fast.collapse).outcome, collapse_verdict(newton.collapse).outcome);
    if (!fast.collapse.stands)
    {
      ASSERT_TRUE(fast.collapse.mechanism.found);
      EXPECT_EQ(fast.collapse.mechanism.pattern, newton.collapse.mechanism.pattern);
      EXPECT_GT(fast.collapse.mechanism.height, 0.5 * newton.collapse.mechanism.height);
      EXPECT_LT(fast.collapse.mechanism.height, 2.0 * newton.collapse.mechanism.height);
    }
  }
}

TEST(Arching, WithTheApexRoundedFDoesNotDependOnNewtonsCap)
{
  // The sharp surface's apex is a vertex without stiffness; Newton near the
  // limit stalls where points pass through it, so F rises with Newton's cap
  // per step (docs/known_limits.md). Rounded (apex_rounding = 0.2), the
  // converged steps take a few iterations and F is the same at a cap of 40
  // as at 150. The rounded surface is inside the sharp one, so its F is at
  // most the sharp one's (lower-bound theorem; the search's F_lo of either
  // is a converged equilibrium).
  const Case cs = shallow_bin(250.0);
  CollapseSettings sharp;
  const Opened o_sharp = open_at(cs, 0.25, sharp);
  CollapseSettings rounded;
  rounded.apex_rounding = 0.2;
  rounded.criterion.max_iterations = 40;
  const Opened o40 = open_at(cs, 0.25, rounded);
  rounded.criterion.max_iterations = 150;
  const Opened o150 = open_at(cs, 0.25, rounded);
  // (Measured: sharp [0.697, 0.699], 150 Newton iterations over the
  // converged steps, at most 119 in one; rounded [0.691, 0.693] at both
  // caps, 39 iterations, at most 16.)
  const CollapseAnalysis &S = o_sharp.collapse, &R40 = o40.collapse, &R150 = o150.collapse;
  for (const CollapseAnalysis* A : {&S, &R40, &R150})
    ASSERT_TRUE(A->determined() and !A->below_range and !A->stands);
  EXPECT_NEAR(R40.factor_of_safety(), R150.factor_of_safety(),
              rounded.criterion.relative_bracket * R150.factor_of_safety());
  EXPECT_LE(R150.F_lo, S.F_hi);
  EXPECT_GT(R150.F_lo, 0.97 * S.F_lo); // it weakens the powder near the apex only
  EXPECT_LT(R40.search.max_newton_converged, 40);
  EXPECT_LT(R40.search.newton_iterations, S.search.newton_iterations);
}

TEST(Arching, ACollapsedDomeFallsOutAndWhatIsLeftIsAnalysedAgain)
{
  // Rounds: past the critical width the first dome collapses; its cells fall
  // out and the rest, back at its filled state, is analysed again until it
  // stands or the whole hopper moves. The first round is the single
  // analysis; the fallen powder leaves the body; the verdict follows the
  // last round.
  const Case cs = shallow_bin(250.0);
  const Opened single = open_at(cs, 0.25);
  Case c = cs;
  c.geometry.outlet_width = 0.25;
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, c, "arching_rounds");
  LinearSolver solver(MPI_COMM_WORLD, "ar_", test::direct_solver_options());
  HopperModel model(hm, c);
  test::fill(model, solver, c);
  CollapseSettings settings;
  settings.max_rounds = 6;
  const CollapseAnalysis A = collapse_in_rounds(model, solver, test::newton(c), c.geometry,
                                                settings);
  ASSERT_FALSE(A.rounds_before.empty());
  const CollapseRound& first = A.rounds_before.front();
  EXPECT_EQ(first.F_lo, single.collapse.F_lo);
  EXPECT_EQ(first.F_hi, single.collapse.F_hi);
  EXPECT_EQ(first.pattern, "local");
  for (const CollapseRound& r : A.rounds_before)
  {
    EXPECT_GT(r.fallen_cells, 0);
    EXPECT_LT(r.F_lo, 1.0); // each round that came before collapsed
  }
  // What is left is the filled powder without what fell.
  EXPECT_NEAR(active_area(model) + fallen_area(A), A.filled_area, 1e-9 * A.filled_area);
  EXPECT_LT(fallen_area(A), A.filled_area);
  // The verdict is the last round's, and says how many came before.
  const CollapseVerdict v = collapse_verdict(A);
  if (A.stands)
    EXPECT_TRUE(v.outcome == "arching" or v.outcome == "rat-holing") << v.outcome;
  else
    EXPECT_TRUE(v.outcome == "mass flow" or v.outcome == "funnel flow" or v.outcome == "flow")
        << v.outcome;
  EXPECT_NE(v.why.find(fmt::format("after {} round", A.rounds_before.size())), std::string::npos)
      << v.why;
}

TEST(Arching, TheRestAfterACollapseReachesTheSameLimitWhetherItRestartsOrGoesOn)
{
  // After a collapse the rest is either placed again from zero stress with
  // the gate closed (restart, the default) or goes on from the round's
  // equilibrium with the fallen cells' force held and released (continue,
  // also the fallback where the restart finds no equilibrium). Two starting
  // states, one limit: for associated flow the limit load does not depend
  // on the stress the body starts from, so the second round's F agrees
  // within the scatter of Newton's path near the limit (about 3 %,
  // docs/known_limits.md), here bracketed to 1 %.
  Case c = shallow_bin(250.0);
  c.geometry.outlet_width = 0.25;
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, c, "arching_rest");
  LinearSolver solver(MPI_COMM_WORLD, "rr_", test::direct_solver_options());
  HopperModel model(hm, c);
  test::fill(model, solver, c);
  const FilledSnapshot filled(model);
  auto two_rounds = [&](bool continues)
  {
    filled.restore(model);
    CollapseSettings settings;
    settings.max_rounds = 2;
    settings.rest_continues = continues;
    settings.later_round_bracket = 0.01; // (the limits compared to 1 %)
    return collapse_in_rounds(model, solver, test::newton(c), c.geometry, settings);
  };
  const CollapseAnalysis restart = two_rounds(false);
  const CollapseAnalysis goes_on = two_rounds(true);
  for (const CollapseAnalysis* A : {&restart, &goes_on})
  {
    ASSERT_EQ(A->rounds_before.size(), 1u) << collapse_verdict(*A).why;
    ASSERT_TRUE(A->determined() and !A->below_range) << collapse_verdict(*A).why;
  }
  // The same first round (the same filled state), the same cells fell.
  EXPECT_EQ(restart.rounds_before[0].F_lo, goes_on.rounds_before[0].F_lo);
  EXPECT_EQ(restart.rounds_before[0].fallen_cells, goes_on.rounds_before[0].fallen_cells);
  EXPECT_EQ(restart.rounds_before[0].rest_placed, "gate closed");
  EXPECT_EQ(goes_on.rounds_before[0].rest_placed, "held force");
  // (Measured: [0.676, 0.680] restarted, [0.672, 0.676] going on.)
  EXPECT_NEAR(goes_on.factor_of_safety() / restart.factor_of_safety(), 1.0, 0.03)
      << "restart [" << restart.F_lo << ", " << restart.F_hi << "], continue [" << goes_on.F_lo
      << ", " << goes_on.F_hi << "]";
  EXPECT_EQ(collapse_verdict(goes_on).outcome, collapse_verdict(restart).outcome);
}

TEST(Arching, ARemainderWithoutStiffnessSaysSoInItsVerdict)
{
  // The tearing test's coarse mesh with 12 rounds ended so: in the last
  // round every release step, at every F down to F_min, met a singular
  // tangent and no mechanism was recorded. No equilibrium (known_limits
  // section 5), and the verdict says why, not only that none was found.
  CollapseAnalysis A;
  A.below_range = true;
  A.F_hi = 0.1;
  A.release_singular = true;
  const CollapseVerdict v = collapse_verdict(A);
  EXPECT_EQ(v.outcome, "flow");
  EXPECT_THAT(v.why, HasSubstr("F < 0.10"));
  EXPECT_THAT(v.why, HasSubstr("singular tangent"));
  A.release_singular = false; // a failure of another kind among them
  EXPECT_THAT(collapse_verdict(A).why, Not(HasSubstr("singular")));
}

TEST(Arching, AnArchWithin5PercentOfItsLimitIsReportedAtTheMargin)
{
  // Case 1's phi_w 20 variation (flow consolidation) ended so: after a dome
  // fell, the rest stood at F = 1.000 and not at 1.031.
  CollapseAnalysis A;
  A.stands = true;
  A.search.confirmed = true;
  A.F_lo = 1.0;
  A.F_hi = 1.031;
  const CollapseVerdict marginal = collapse_verdict(A);
  EXPECT_EQ(marginal.outcome, "arching");
  EXPECT_THAT(marginal.why, HasSubstr("at the margin: no equilibrium at F = 1.031"));
  A.F_lo = 1.2;
  A.F_hi = 1.206;
  const CollapseVerdict safe = collapse_verdict(A);
  EXPECT_EQ(safe.outcome, "arching");
  EXPECT_THAT(safe.why, Not(HasSubstr("margin")));
  A.marginal_factor = 1.25; // [opening] marginal_factor: a designer's own margin
  EXPECT_THAT(collapse_verdict(A).why, HasSubstr("at the margin: no equilibrium at F = 1.206"));
}

TEST(Arching, TheStaticLimitOverrulesANewtonSearchThatStopsShortOfIt)
{
  // The rule alone, on the figures measured (case 1 at 44.7 mm on M1: the
  // search's [0.960, 0.966] against the static limit's 0.997). The search's
  // equilibria are admissible fields of the same discrete problem, so its F
  // can only be below the static limit's.
  CollapseAnalysis A;
  A.search.confirmed = true;
  A.search.lo = A.F_lo = 0.960;
  A.search.hi = A.F_hi = 0.966;
  A.static_limit.computed = true;
  A.static_limit.F = 0.997; // fixed or associated walls: the FE's own problem
  EXPECT_THAT(static_limit_overrules(A), HasSubstr("3.4 % below the static limit's 0.997"));
  EXPECT_NEAR(A.search_shortfall(), 1 - 0.963 / 0.997, 1e-12);

  // Within its usual shortfall and on the same side of 1: the search stands.
  A.search.lo = 0.985;
  A.search.hi = 0.990;
  EXPECT_EQ(static_limit_overrules(A), "");
  // ... but not where the static limit proves that it stands.
  A.static_limit.F = 1.004;
  EXPECT_THAT(static_limit_overrules(A), HasSubstr("that it stands"));
  // A bracket that straddles 1 is the search's collapse (no equilibrium
  // was found at F = 1), though its midpoint is above 1.
  A.static_limit.F = 1.002;
  A.search.lo = 0.9994;
  A.search.hi = 1.0042;
  EXPECT_THAT(static_limit_overrules(A), HasSubstr("that it stands"));
  A.search.lo = 1.0006; // equilibrium at 1: it stands either way
  EXPECT_EQ(static_limit_overrules(A), "");
  // F not determined (Newton failed without a mechanism).
  A.search.confirmed = false;
  A.search.lo = 0.9;
  EXPECT_THAT(static_limit_overrules(A), HasSubstr("F was not determined"));
  A.search.confirmed = true;

  // The non-dilating wall whose dilatancy matters has only the bracket:
  // it decides where its lower end is above 1 and the search says collapse.
  A.static_limit.non_dilating_wall = true;
  A.static_limit.F = 1.2;
  A.static_limit.F_wall = 1.1;   // 8 % below the associated wall's: not F
  A.static_limit.F_lower = 1.02;
  EXPECT_FALSE(std::isfinite(A.static_limit.own_F()));
  EXPECT_THAT(static_limit_overrules(A), HasSubstr("adhesion alone) 1.020"));
  A.static_limit.F_lower = 0.98; // the bracket holds 1: the search decides
  EXPECT_EQ(static_limit_overrules(A), "");

  // Never with the material's flow rule (the static limit is then only an
  // upper bound of the search's), nor where the static limit is the search.
  A.static_limit = {};
  A.static_limit.computed = true;
  A.static_limit.F = 0.997;
  A.search.lo = 0.960;
  A.search.hi = 0.966;
  A.associated = false;
  EXPECT_EQ(static_limit_overrules(A), "");
  A.associated = true;
  A.by_static_limit = true;
  EXPECT_EQ(static_limit_overrules(A), "");
  A.by_static_limit = false;

  // Overruled: F is the static limit's, and the verdict says why.
  A.overruled = static_limit_overrules(A);
  A.F_lo = A.F_hi = 0.997;
  EXPECT_TRUE(A.determined() and A.F_by_static_limit());
  const CollapseVerdict v = collapse_verdict(A);
  EXPECT_THAT(v.why, HasSubstr("F = 0.997 < 1"));
  EXPECT_THAT(v.why, HasSubstr("F is the static limit's: the Newton search's F = 0.963"));
  // Where it stands by the static limit alone, no load step reached F = 1,
  // so tearing (which needs that equilibrium) was not checked: it says so.
  A.F_lo = A.F_hi = 1.025;
  A.stands = true;
  A.tearing_enabled = true;
  const CollapseVerdict arch = collapse_verdict(A);
  EXPECT_EQ(arch.outcome, "arching");
  EXPECT_THAT(arch.why, HasSubstr("F = 1.025 >= 1"));
  EXPECT_THAT(arch.why, HasSubstr("Tearing was not checked"));
}

TEST(Arching, FlowConsolidationIsJenikesRadialFieldInTheConvergingSection)
{
  // Case 1's cohesion law (intercept fit), coarse mesh: after the flow
  // consolidation every converging-section cell has s1 = rho g r s(theta)
  // (1 + sin delta) of the radial field at its centroid and c = c0 + c1 s1;
  // the straight section keeps the filling's history.
  Case cs = shallow_bin(0.0);
  cs.geometry.height_straight = 0.3;
  cs.material.c0 = 32.5;
  cs.material.c1 = 0.1669;
  cs.model.degree = 1;
  cs.opening.consolidation = "flow";
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, cs, "flow_consolidation");
  LinearSolver solver(MPI_COMM_WORLD, "fc_", test::direct_solver_options());
  HopperModel model(hm, cs);
  test::fill(model, solver, cs);
  const auto& m = model.material();
  auto value = [&](const MaterialState::Field& f, std::int32_t cell) { return m.value(f, cell); };
  std::vector<double> s1_filled;
  for (std::int32_t cell : model.powder_cells())
    s1_filled.push_back(value(m.s1_hist(), cell));

  PowderLaws laws(model, cs.material, cs.filling);
  const FlowConsolidation fc = apply_flow_consolidation(model, laws, cs);
  ASSERT_TRUE(fc.field.exists);
  EXPECT_GT(fc.cells, 0);
  // An independent evaluation: the field solved again, s(theta) read off at
  // the nearest profile point (one every 0.2 deg: within 0.2 %, where the
  // code interpolates linearly).
  const analytic::RadialFieldSolution field = analytic::solve_radial_stress_field(
      analytic::ChannelShape::plane, cs.material.delta, cs.walls.friction_angle,
      cs.geometry.half_angle_deg());
  const double alpha = cs.geometry.half_angle_deg() * M_PI / 180;
  const double y_apex = -0.5 * cs.geometry.outlet_width / std::tan(alpha);
  const std::vector<double> mid = [&]
  {
    std::vector<std::int32_t> cells = model.powder_cells();
    return dolfinx::mesh::compute_midpoints(*model.mesh(), 2, cells);
  }();
  int converging = 0, straight = 0;
  for (std::size_t i = 0; i < model.powder_cells().size(); ++i)
  {
    const std::int32_t cell = model.powder_cells()[i];
    const double x = mid[3 * i], y = mid[3 * i + 1];
    const double s1 = value(m.s1_hist(), cell);
    EXPECT_NEAR(value(m.cohesion(), cell), cs.material.c0 + cs.material.c1 * s1,
                1e-9 * (1 + s1));
    if (y > cs.geometry.height_converging)
    {
      EXPECT_EQ(s1, s1_filled[i]);
      ++straight;
      continue;
    }
    const double theta = std::atan2(std::abs(x), y - y_apex) * 180 / M_PI;
    std::size_t k = 0;
    for (std::size_t j = 1; j < field.theta_deg.size(); ++j)
      if (std::abs(field.theta_deg[j] - theta) < std::abs(field.theta_deg[k] - theta))
        k = j;
    const double expected = value(m.rho(), cell) * cs.model.gravity
                            * std::hypot(x, y - y_apex) * field.s[k]
                            * (1 + std::sin(cs.material.delta * M_PI / 180));
    EXPECT_NEAR(s1, expected, 5e-3 * expected) << "theta " << theta << " deg, r "
                                                << std::hypot(x, y - y_apex) << " m";
    ++converging;
  }
  EXPECT_GT(converging, 10);
  EXPECT_GT(straight, 10);
  // Flow consolidates the outlet far less than the filling with the gate
  // closed (case 1: 381 against 6255 Pa).
  EXPECT_LT(fc.s1_outlet_flow, 0.5 * fc.s1_outlet_filling);
}

TEST(Arching, AFailedFactorisationDoesNotEndTheAnalysis)
{
  // bench/arching.py's walls series (phi_w = 25 deg) met this trial: the
  // gate release at F = 1 runs away (a mechanism), and the factorisation of
  // an iterate fails (MUMPS). Before LinearSolver reset its KSP after a
  // failed preconditioner, every later solve failed in 0 Newton iterations,
  // down to F_min, and F was "below 0.1". Now it is bracketed. (With the
  // residual line search, on whose path the failed factorisation lies; the
  // directional one does not meet it here. Where the release stops depends
  // on its rules; the failure is met in it and again in the search, at
  // F = 0.78: both logs are read.)
  Case cs = shallow_bin(250.0);
  cs.walls.friction_angle = 25.0;
  CollapseSettings residual_line_search;
  residual_line_search.line_search = LineSearch::residual;
  const Opened o = open_at(cs, 0.23865951683748168, residual_line_search);
  bool factorisation_failed = false;
  for (const auto* log : {&o.collapse.gate_release_log, &o.collapse.search.log})
    for (const std::string& line : *log)
      factorisation_failed = factorisation_failed or line.find("DIVERGED_PC_FAILED") != std::string::npos;
  EXPECT_TRUE(factorisation_failed) << "the trial no longer meets the failure it tests";
  ASSERT_TRUE(o.collapse.determined());
  EXPECT_FALSE(o.collapse.below_range);
  EXPECT_GT(o.collapse.factor_of_safety(), 0.6);
  EXPECT_LT(o.collapse.factor_of_safety(), 0.9);
}

TEST(Arching, NearTheLimitNewtonReachesTheEquilibriaBacktrackingStoppedShortOf)
{
  // Case 1 with flow consolidation over the 80 mm outlet, P2 on the 40/10 mm
  // mesh: residual backtracking stalled from F = 0.61 up (steps of 0.1-0.3 %
  // failing with alpha = 1/64 at almost every iteration), F ">= 0.607" and
  // not determined, where equilibria exist up to 0.744 (docs/numerics.md,
  // "Newton near a limit load"). The directional line search reaches them
  // and confirms the bracket; with Newton capped at 40 iterations per step F
  // was 0.745, at the default 150 it is 0.791 (0.799 at 300 and 600).
  Case cs = read_case(test::source("cases/case1_collapse.toml"));
  cs.mesh.size_bulk = 0.04;
  cs.mesh.size_outlet = 0.01;
  cs.mesh.size_transition = 0.01;
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, cs, "limit_newton");
  LinearSolver solver(MPI_COMM_WORLD, "ln_", test::direct_solver_options());
  HopperModel model(hm, cs);
  test::fill(model, solver, cs);
  PowderLaws laws(model, cs.material, cs.filling);
  apply_flow_consolidation(model, laws, cs);
  const CollapseAnalysis A = collapse_outlet(model, solver, test::newton(cs), cs.geometry);
  EXPECT_TRUE(A.release_mechanism); // it collapses at F = 1
  ASSERT_TRUE(A.determined()) << fmt::format("F_lo {}", A.F_lo);
  EXPECT_EQ(A.search.unclassified, 0);
  EXPECT_GE(A.F_lo, 0.78);  // 0.789 measured: beyond the cap-40 0.744 and backtracking's 0.607
  EXPECT_LE(A.F_hi, 0.82);  // 0.801 at cap 600 (Jenike's plateau k c1 ff = 0.73, docs/model.md 15)
  EXPECT_LE(A.search.steps, 20); // 8 measured
  // What a step at Newton's cap buys nothing for is not tried: the release
  // at F = 1 ends when the step to no support is a mechanism from a second
  // support (it tried 3 more, each from half the last support, all at the
  // cap), and the bracket's upper end, last tried from the final F_lo, is
  // not tried again from there (an identical attempt).
  int release_failures = 0;
  for (const std::string& line : A.gate_release_log)
    release_failures += line.find("no convergence") != std::string::npos;
  EXPECT_EQ(release_failures, CollapseSettings{}.release_mechanisms); // 2
  ASSERT_GE(A.search.log.size(), 2u);
  EXPECT_NE(A.search.log.back(), A.search.log[A.search.log.size() - 2]);
}

namespace
{
/// Active cells (owned, all ranks) whose points are mostly on the tension
/// cut-off in `a`'s equilibrium at F = 1 and that touch the void: a facet
/// on the outlet, or shared with an inactive cell. Counted from the mesh's
/// own connectivity, not from CellGraph, which tearing uses.
std::int64_t exposed_at_cutoff(const HopperModel& model, const CollapseAnalysis& a)
{
  const auto& topology = model.mesh()->topology();
  const std::int32_t owned = topology.index_map(2)->size_local();
  auto c_to_f = topology.connectivity(2, 1);
  auto f_to_c = topology.connectivity(1, 2);
  if (!f_to_c)
    throw std::runtime_error("exposed_at_cutoff: no facet-to-cell connectivity");
  std::vector<char> active(owned + topology.index_map(2)->num_ghosts(), 0);
  auto flag = model.active_flag()->x()->array();
  for (std::size_t c = 0; c < active.size(); ++c)
    active[c] = flag[model.cell_space()->dofmap()->cell_dofs(c)[0]] > 0.5;
  const auto tags = model.boundary();
  std::vector<std::int32_t> outlet;
  for (std::size_t i = 0; i < tags->indices().size(); ++i)
    if (tags->values()[i] == OUTLET)
      outlet.push_back(tags->indices()[i]);
  std::int64_t n = 0;
  for (std::int32_t c = 0; c < owned; ++c)
  {
    if (!active[c] or a.tension_cutoff_fraction[c] < kTornPointFraction)
      continue;
    bool open = false;
    for (std::int32_t f : c_to_f->links(c))
    {
      open = open or std::find(outlet.begin(), outlet.end(), f) != outlet.end();
      for (std::int32_t other : f_to_c->links(f))
        open = open or !active[other];
    }
    n += open;
  }
  MPI_Allreduce(MPI_IN_PLACE, &n, 1, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD);
  return n;
}
} // namespace

TEST(Arching, CellsAtTheTensionCutOffOnTheCavitySurfaceTearOff)
{
  // With a tensile strength of a tenth of the apex (42 Pa for c = 250 Pa)
  // a 0.12 m outlet (0.6 of the critical width with the default cut-off)
  // collapses in a small dome; what stands over the cavity then has cells
  // at the cut-off on its surface, which tear off, and the cavity grows
  // round by round, tearing and collapsing in turn (measured here with 12
  // rounds allowed: 7 collapses and 4 tearings, a channel to the top; the
  // rest restarted with the gate closed found no equilibrium after rounds
  // 9 and 11 and went on from the round's equilibrium; in round 12 what was
  // left, 27 % of the powder, had a singular tangent at every release
  // step). Four rounds are analysed.
  Case cs = shallow_bin(250.0);
  cs.material.tension_cutoff = 0.1;
  cs.geometry.outlet_width = 0.12;
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, cs, "arching_tearing");
  LinearSolver solver(MPI_COMM_WORLD, "at_", test::direct_solver_options());
  HopperModel model(hm, cs);
  test::fill(model, solver, cs);
  const FilledSnapshot filled(model);

  CollapseSettings settings;
  settings.max_rounds = 4;
  const CollapseAnalysis A = collapse_in_rounds(model, solver, test::newton(cs), cs.geometry,
                                                settings);
  const CollapseVerdict v = collapse_verdict(A);
  ASSERT_GT(A.tearing_rounds(), 0) << v.why;
  for (const CollapseRound& r : A.rounds_before)
  {
    EXPECT_GT(r.fallen_cells, 0);
    if (r.torn())
      EXPECT_GE(r.F_lo, 1.0); // a round that tore stood
    else
      EXPECT_LT(r.F_lo, 1.0); // one that collapsed did not
  }
  EXPECT_THAT(v.why, HasSubstr("of tearing"));
  // Where the last round stands, tearing stops only where nothing open to
  // the void is at the cut-off, or where the rounds ran out with some.
  if (A.stands)
  {
    ASSERT_FALSE(A.tension_cutoff_fraction.empty());
    const std::int64_t exposed = exposed_at_cutoff(model, A);
    if (A.tearing_checked)
      EXPECT_EQ(exposed, 0);
    else
    {
      EXPECT_TRUE(A.rounds_exhausted);
      EXPECT_GT(A.torn_left, 0);
      EXPECT_GT(exposed, 0);
    }
  }
  // What is left is the filled powder without what fell.
  EXPECT_NEAR(active_area(model) + fallen_area(A), A.filled_area, 1e-9 * A.filled_area);

  // Tearing does not change the first round: without it, the same bracket.
  filled.restore(model);
  settings.tearing = false;
  settings.max_rounds = 1;
  const CollapseAnalysis B = collapse_in_rounds(model, solver, test::newton(cs), cs.geometry,
                                                settings);
  ASSERT_FALSE(A.rounds_before.empty());
  EXPECT_EQ(B.F_lo, A.rounds_before.front().F_lo);
  EXPECT_EQ(B.F_hi, A.rounds_before.front().F_hi);
  EXPECT_THAT(collapse_verdict(B).why, Not(HasSubstr("tear")));
}
