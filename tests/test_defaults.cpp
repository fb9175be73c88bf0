// One place for defaults: the code's fallbacks are the benchmarked values of
// cases/case1.toml, so a case that leaves a table out runs as case 1 does.
#include "case_config.h"
#include "collapse.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>

using namespace hopper;

namespace
{
/// Case 1 with only what has no default: title, material, geometry, walls.
Case minimal_case1()
{
  const auto dir = test::scratch_dir(MPI_COMM_SELF, "defaults");
  const auto file = dir / "minimal.toml";
  std::ofstream(file) << "title = \"case 1 without optional tables\"\n"
                      << "material = \"" << test::source("cases/materials/flour.toml").string()
                      << "\"\n"
                      << "[geometry]\nwidth = 0.550\noutlet_width = 0.080\n"
                      << "height_straight = 1.410\nheight_converging = 0.240\n"
                      << "[walls]\nfriction_angle = 10.0\n";
  return read_case(file);
}

using Options = std::vector<std::pair<std::string, std::string>>;
Options sorted(Options o)
{
  std::sort(o.begin(), o.end());
  return o;
}
} // namespace

TEST(Defaults, ACaseWithoutOptionalTablesRunsAsCase1)
{
  const Case shipped = read_case(test::source("cases/case1.toml"));
  const Case minimal = minimal_case1();

  const FillingSettings &a = minimal.filling, &b = shipped.filling;
  EXPECT_EQ(a.layers, b.layers);
  EXPECT_EQ(a.air, b.air);
  EXPECT_EQ(a.lagged, b.lagged);
  EXPECT_EQ(a.tolerance, b.tolerance);
  EXPECT_EQ(a.max_iterations, b.max_iterations);
  EXPECT_EQ(a.acceleration, b.acceleration);
  EXPECT_EQ(a.anderson_depth, b.anderson_depth);
  EXPECT_EQ(a.closure, b.closure);
  EXPECT_EQ(a.max_anisotropy, b.max_anisotropy);
  EXPECT_EQ(a.output_every, b.output_every);

  const OpeningSettings &o = minimal.opening, &p = shipped.opening;
  EXPECT_EQ(o.enabled, p.enabled);
  EXPECT_EQ(o.unloading_factor, p.unloading_factor);
  EXPECT_EQ(o.clip_tension, p.clip_tension);
  EXPECT_EQ(o.region, p.region);
  EXPECT_EQ(o.max_steps, p.max_steps);
  EXPECT_EQ(o.mass_flow_wall_fraction, p.mass_flow_wall_fraction);
  EXPECT_EQ(o.mass_flow_fallen_fraction, p.mass_flow_fallen_fraction);
  EXPECT_EQ(o.newton_max_iterations, p.newton_max_iterations);
  EXPECT_EQ(o.retry_stalled_steps, p.retry_stalled_steps);
  // ... and the collapse analysis called from code (the tests) as from a case.
  const CollapseSettings code;
  EXPECT_EQ(code.criterion.max_iterations, o.newton_max_iterations);
  EXPECT_EQ(code.retry_stalled_steps, o.retry_stalled_steps);
  EXPECT_EQ(code.marginal_factor, o.marginal_factor);

  EXPECT_EQ(minimal.mesh.size_bulk, shipped.mesh.size_bulk);
  EXPECT_EQ(minimal.mesh.size_outlet, shipped.mesh.size_outlet);
  EXPECT_EQ(minimal.mesh.size_transition, shipped.mesh.size_transition);
  EXPECT_EQ(minimal.mesh.refine_radius, shipped.mesh.refine_radius);

  EXPECT_EQ(minimal.walls.condition, shipped.walls.condition);
  EXPECT_EQ(minimal.walls.adhesion, shipped.walls.adhesion);
  EXPECT_EQ(minimal.walls.gamma0, shipped.walls.gamma0);
  EXPECT_EQ(minimal.walls.theta, shipped.walls.theta);

  EXPECT_EQ(minimal.model.degree, shipped.model.degree);
  EXPECT_EQ(minimal.model.formulation, shipped.model.formulation);
  EXPECT_EQ(minimal.model.gravity, shipped.model.gravity);

  EXPECT_EQ(minimal.solver.newton_rtol, shipped.solver.newton_rtol);
  EXPECT_EQ(minimal.solver.newton_max_iterations, shipped.solver.newton_max_iterations);
  EXPECT_EQ(sorted(minimal.solver.petsc_options), sorted(shipped.solver.petsc_options));
}
