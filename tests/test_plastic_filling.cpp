// The hopper with Mohr-Coulomb plasticity ([model] material = "mohr_coulomb",
// forms/plastic_equilibrium.py, src/plasticity/material_points.h): limits
// with known answers and the properties of the filled state.
#include "hopper_model.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace hopper;

namespace
{
Case plastic_case(int degree = 1)
{
  Case c = test::coarse_case1();
  c.model.formulation = "plane_strain";
  c.model.material = "mohr_coulomb";
  c.model.degree = degree;
  c.walls.theta = 0;
  c.opening.enabled = false;
  return c;
}

double max_abs_difference(const std::vector<double>& a, const std::vector<double>& b)
{
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    d = std::max(d, std::abs(a[i] - b[i]));
  double g = 0;
  MPI_Allreduce(&d, &g, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  return g;
}

double max_abs(const std::vector<double>& a) { return max_abs_difference(a, std::vector<double>(a.size(), 0.0)); }


/// Uniform cohesionless powder in a frictionless bin (P2, one solve, no
/// material laws): returns the cell stresses and the model's yield fractions.
std::pair<test::CellStress, std::array<double, 2>> frictionless_bin(double nu)
{
  Case c = plastic_case(2); // P2: the closed form is in the FE space
  c.walls.condition = WallCondition::slip;
  c.material.nu = nu;
  c.material.c0 = c.material.c1 = 0; // cohesionless
  HopperMesh hm = test::rectangle_bin(MPI_COMM_WORLD, 0.25, 1.0, 3, 12);
  HopperModel model(hm, c);
  LinearSolver solver(MPI_COMM_WORLD, "pf_", test::direct_solver_options());
  // The elastic predictor, then the plastic solve from it (as the filling).
  model.set_plastic_parameters(true);
  const NewtonReport e = model.solve(solver, {1e-11, 50});
  EXPECT_TRUE(e.converged) << e.message << ::testing::PrintToString(e.residuals);
  EXPECT_LE(e.iterations, 2); // a linear problem: one step, one check
  model.set_plastic_parameters();
  const NewtonReport r = model.solve(solver, {1e-11, 50});
  EXPECT_TRUE(r.converged) << r.message << ::testing::PrintToString(r.residuals);
  model.commit_state();
  return {test::cell_stress(model), model.plastic_fractions()};
}
} // namespace

TEST(PlasticFilling, HugeCohesionIsTheElasticFillToRoundOff)
{
  // Where nothing yields the incremental elastoplastic model is the elastic
  // one: one layer from u = 0, the same fixed point of the material laws,
  // the same Nitsche walls (theta = 0). P1 (DG0 state) and P2 (the state at
  // the three Gauss points, read through DG1 on the wall facets).
  for (int degree : {1, 2})
  {
    Case elastic = plastic_case(degree);
    elastic.model.material = "elastic";
    Case plastic = plastic_case(degree);
    plastic.material.c0 = 1e12;
    HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, elastic, "plastic_elastic_limit");
    LinearSolver solver(MPI_COMM_WORLD, "pf_", test::direct_solver_options());
    HopperModel me(hm, elastic), mp(hm, plastic);
    const FillingResult fe = test::fill(me, solver, elastic);
    const FillingResult fp = test::fill(mp, solver, plastic);
    ASSERT_EQ(fe.layers.size(), fp.layers.size());
    EXPECT_EQ(fe.layers[0].fixed_point_iterations, fp.layers[0].fixed_point_iterations);
    const auto& ue = me.displacement()->x()->array();
    const auto& up = mp.displacement()->x()->array();
    const std::vector<double> a(ue.begin(), ue.end()), b(up.begin(), up.end());
    EXPECT_LT(max_abs_difference(a, b), 1e-8 * max_abs(a)) << "P" << degree;
    EXPECT_EQ(fp.layers[0].yielded_fraction, 0.0);
    // Wall forces: the same Nitsche tractions.
    EXPECT_NEAR(fe.reactions().wall_converging[1], fp.reactions().wall_converging[1],
                1e-8 * fe.reactions().weight);
    EXPECT_NEAR(fe.reactions().wall_straight[1], fp.reactions().wall_straight[1],
                1e-8 * fe.reactions().weight);
  }
}

TEST(PlasticFilling, FrictionlessBinAboveRankineStaysElasticAtK0)
{
  // nu = 0.3: K0 = nu/(1 - nu) = 0.43 lies above the active Rankine ratio
  // Ka = (1 - sin phi)/(1 + sin phi) = 0.32 of phi = atan 0.6: at rest the
  // cohesionless powder does not yield, s_v = rho g (H - y), s_h = K0 s_v.
  const double nu = 0.3;
  const auto [cs, fractions] = frictionless_bin(nu);
  const Case c = plastic_case();
  const double rho_g = c.material.rho0 * c.model.gravity;
  for (std::size_t i = 0; i < cs.y.size(); ++i)
  {
    EXPECT_NEAR(cs.s_v[i], rho_g * (1.0 - cs.y[i]), 1e-7 * rho_g);
    EXPECT_NEAR(cs.s_h[i], nu / (1 - nu) * cs.s_v[i], 1e-7 * rho_g);
  }
  EXPECT_EQ(fractions[0], 0.0);
}

TEST(PlasticFilling, FrictionlessBinBelowRankineYieldsToTheActiveState)
{
  // nu = 0.2: the elastic K0 = 0.25 lies below Ka = 0.32, outside the yield
  // locus. The plastic state is Rankine's active state everywhere:
  // s_h = Ka s_v with the same s_v = rho g (H - y).
  const auto [cs, fractions] = frictionless_bin(0.2);
  const Case c = plastic_case();
  const double sin_phi = std::sin(std::atan(c.material.m));
  const double Ka = (1 - sin_phi) / (1 + sin_phi);
  const double rho_g = c.material.rho0 * c.model.gravity;
  for (std::size_t i = 0; i < cs.y.size(); ++i)
  {
    EXPECT_NEAR(cs.s_v[i], rho_g * (1.0 - cs.y[i]), 1e-7 * rho_g);
    EXPECT_NEAR(cs.s_h[i], Ka * cs.s_v[i], 1e-7 * rho_g);
  }
  EXPECT_GT(fractions[0], 0.99); // every point yields (to round-off at the top)
}

TEST(PlasticFilling, Case1FilledStateIsAdmissibleAndInEquilibrium)
{
  // Case 1 in plane strain, three layers: every committed stress satisfies
  // the yield criterion to round-off, some points near the walls do yield,
  // the supports carry the weight, and the fixed point converged.
  Case c = plastic_case();
  c.filling.layers = 3;
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, c, "plastic_case1");
  LinearSolver solver(MPI_COMM_WORLD, "pf_", test::direct_solver_options());
  HopperModel model(hm, c);
  const FillingResult f = test::fill(model, solver, c);
  ASSERT_EQ(f.layers.size(), 3u);
  for (const LayerRecord& l : f.layers)
  {
    EXPECT_TRUE(l.fixed_point_converged) << "layer " << l.layer;
    EXPECT_LT(l.max_yield_excess, 1e-9) << "layer " << l.layer;
    EXPECT_LT(l.reactions.vertical_imbalance(), 1e-8) << "layer " << l.layer;
  }
  EXPECT_GT(f.layers.back().yielded_fraction, 0.0);
  EXPECT_LT(f.layers.back().yielded_fraction, 0.5);
}

TEST(PlasticFilling, ALayerThatFailsAtOnceIsPlacedInStepsOfItsWeight)
{
  // Case 1's collapse case between rigid (fixed) walls on the coarse mesh:
  // Newton does not converge for layer 5 at its whole weight, from the last
  // state nor from the elastic predictor (it did not fill before the
  // steps). Placed in steps of its weight, every layer is an admissible
  // equilibrium, and the steps leave no scaled density behind: the weight
  // the supports carry is that of the powder at its own densities.
  Case c = read_case(test::source("cases/case1_collapse.toml"));
  c.mesh.size_bulk = 0.04;
  c.mesh.size_outlet = c.mesh.size_transition = 0.01;
  c.walls.condition = WallCondition::fixed;
  c.opening.enabled = false;
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, c, "plastic_fixed_walls");
  LinearSolver solver(MPI_COMM_WORLD, "pf_", test::direct_solver_options());
  HopperModel model(hm, c);
  const FillingResult f = test::fill(model, solver, c);
  ASSERT_EQ(f.layers.size(), static_cast<std::size_t>(c.filling.layers));
  int stepped = 0;
  for (const LayerRecord& l : f.layers)
  {
    EXPECT_LT(l.max_yield_excess, 1e-9) << "layer " << l.layer;
    EXPECT_LT(l.reactions.vertical_imbalance(), 1e-8) << "layer " << l.layer;
    stepped += l.weight_steps > 1;
  }
  EXPECT_GE(stepped, 1) << "no layer needed steps: the test no longer tests them";
  double weight = 0;
  const MaterialState& m = model.material();
  const std::int32_t owned = model.mesh()->topology().index_map(2)->size_local();
  for (std::int32_t cell : model.powder_cells())
    if (cell < owned)
      weight += m.value(m.rho(), cell) * cell_shape(*model.mesh(), cell).area;
  MPI_Allreduce(MPI_IN_PLACE, &weight, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  weight *= c.model.gravity;
  // (The reactions are those of the last solve; the densities moved on by
  // the last update of the laws, within the fixed point's tolerance: 8e-5
  // measured. Half a layer's weight left scaled would be ~5 %.)
  EXPECT_NEAR(f.layers.back().reactions.weight, weight, 1e-3 * weight);
}
