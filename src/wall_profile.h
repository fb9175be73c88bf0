// Wall pressures at the end of filling: per wall cell, the normal pressure,
// the shear, K = s_h/s_v and the mobilised friction, ordered along each wall
// from the outlet; with Janssen's curve for the straight section computed
// with the FE's own K and mean density (docs/model.md section 8).
#pragma once

#include "case_config.h"
#include "hopper_model.h"

#include <array>
#include <cmath>
#include <filesystem>
#include <optional>
#include <nlohmann/json.hpp>

namespace hopper
{

struct WallProfilePoint
{
  int side;          // +1: wall at x > 0, -1: x < 0 (full model)
  int part;          // WALL_STRAIGHT or WALL_CONVERGING
  double s;          // distance along the wall from the outlet edge (m)
  double x, y;       // facet midpoint
  double sigma_n;    // wall normal pressure (Pa, compression +)
  double tau;        // wall shear on the powder, up the wall + (Pa)
  double K;          // s_h/s_v in the wall cell
};

/// Gather the wall cells on rank 0 and order them (empty on other ranks).
std::vector<WallProfilePoint> wall_profile(HopperModel& model);

/// The wall pressures at a glance, with Janssen beside them.
struct WallSummary
{
  std::array<double, 2> K_range_wall{INFINITY, -INFINITY}; // where the wall is pressed
  double mean_density = 0;                // used for Janssen (the FE's whole powder)
  std::optional<double> K_straight_wall_mean; // the FE's K for Janssen (none: short bin)
  struct JanssenComparison
  {
    double mean_ratio_fe_to_janssen, max_deviation;
    int points;
  };
  std::optional<JanssenComparison> janssen_straight_wall; // none without wall friction
  /// EN 1991-4 filling pressures on the converging wall (with the FE's K and
  /// mean density, p_vft from Janssen at the transition), over its middle
  /// half (a quarter of its height away from the gate and the transition).
  std::optional<JanssenComparison> en1991_converging_wall;
  /// Heights (m) of the lowest and highest straight-wall cell below the top
  /// width that the powder has left (no contact pressure; the top surface
  /// presses on nothing, so it is left out); none if it presses everywhere.
  std::optional<std::array<double, 2>> straight_wall_separated;
};

/// Write wall_profile.csv and janssen.csv into `dir` (rank 0) and summarise:
/// K ranges, the FE K and mean density used for Janssen, and the
/// FE/Janssen ratio on the straight wall below one width from the top and
/// half a width above the transition, and against EN 1991-4 on the
/// converging wall (empty on other ranks).
WallSummary write_wall_profile(MPI_Comm comm, const std::vector<WallProfilePoint>& profile,
                               const Geometry& geometry, double wall_friction, double gravity,
                               double mean_density, const std::filesystem::path& dir);

void to_json(nlohmann::json& j, const WallSummary& w);

} // namespace hopper
