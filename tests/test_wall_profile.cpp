// The wall summary of a filled hopper (src/wall_profile.h) against the
// analytical references it quotes: Janssen on the straight wall, EN 1991-4
// on the converging wall, and where the powder leaves the straight wall.
#include "wall_profile.h"
#include "test_support.h"

#include <gtest/gtest.h>

using namespace hopper;

namespace
{
WallSummary filled_summary(Case c, const std::string& name)
{
  HopperMesh hm = test::hopper_mesh(MPI_COMM_WORLD, c, name);
  LinearSolver solver(MPI_COMM_WORLD, "wp_", test::direct_solver_options());
  HopperModel model(hm, c);
  const FillingResult f = test::fill(model, solver, c);
  const FilledState s = measure_filled_state(model, f.reactions(), c.model.gravity);
  return write_wall_profile(MPI_COMM_WORLD, wall_profile(model), c.geometry, c.walls.mu(),
                            c.model.gravity, s.mean_density,
                            test::scratch_dir(MPI_COMM_WORLD, name));
}
} // namespace

TEST(WallProfile, Case1AgreesWithJanssenAndEN1991AndSeparatesAtTheTransition)
{
  // Case 1 (coarse) in plane strain. Measured at the default mesh: FE/Janssen
  // 0.94 on the straight wall, FE/EN 1991-4 0.94 on the converging wall, the
  // powder off the straight wall from the transition (0.24 m) to 0.30 m.
  Case c = test::coarse_case1();
  c.model.formulation = "plane_strain";
  const WallSummary w = filled_summary(c, "wall_profile_case1");
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  if (rank != 0)
    return; // the summary is rank 0's
  ASSERT_TRUE(w.janssen_straight_wall);
  EXPECT_GT(w.janssen_straight_wall->mean_ratio_fe_to_janssen, 0.85);
  EXPECT_LT(w.janssen_straight_wall->mean_ratio_fe_to_janssen, 1.05);
  ASSERT_TRUE(w.en1991_converging_wall);
  EXPECT_GT(w.en1991_converging_wall->mean_ratio_fe_to_janssen, 0.8);
  EXPECT_LT(w.en1991_converging_wall->mean_ratio_fe_to_janssen, 1.2);
  ASSERT_TRUE(w.straight_wall_separated);
  const double transition = c.geometry.height_converging;
  EXPECT_GE((*w.straight_wall_separated)[0], transition);
  EXPECT_LT((*w.straight_wall_separated)[1], transition + 0.5 * c.geometry.width);
}
