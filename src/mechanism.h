// The collapse mechanism of the collapse analysis (docs/model.md section 15):
// the displacement increment of the last step beyond collapse, from the
// last equilibrium (Griffiths & Lane 1999 draw the same field), and what it
// says about how the hopper empties.
//
// A cell "moves" where its mean increment is at least `moving_threshold`
// of the largest cell's. A wall "slips" where a moving cell on it moves
// along it (the wall is rigid: the tangential motion of the powder on it is
// its slip). The pattern of the mechanism:
//   - mass flow: the moving region reaches the top surface and at least
//     mass_flow_wall_fraction (default half) of the converging wall slips
//     (the whole content moves, along the walls);
//   - funnel flow: the moving region reaches the top, but less of the
//     converging wall slips (a channel moves, the powder at the walls
//     stays);
//   - local: the moving region does not reach the top: what collapses is a
//     dome over the outlet (the arch that fails), its height and width are
//     reported.
// With F >= 1 the powder stands and the mechanism is the one it WOULD form
// with its strength divided by F: the shape of the arch's failure.
#pragma once

#include "cascade.h"
#include "case_config.h"
#include "hopper_model.h"

#include <nlohmann/json.hpp>

#include <string>

namespace hopper
{

struct Mechanism
{
  bool found = false;               // an increment was recorded
  double max_increment = 0;         // m, largest cell-mean |du| (the scale)
  double moving_threshold = 0.1;    // of max_increment
  double moving_area_fraction = 0;  // of the active powder's area
  bool reaches_top = false;         // a moving cell touches the top surface
  double converging_wall_slip = 0;  // fraction of its wall cells that slip
  double straight_wall_slip = 0;
  double height = 0;                // m, highest moving cell centroid over the outlet
  double width_at_outlet = 0;       // m, full width of the moving region at y <= B/4
  std::string pattern;              // "mass flow", "funnel flow", "local"
  std::string why;
  /// |du| cell mean / max_increment of this rank's cells (for pictures).
  std::vector<double> cell_magnitude;
};

/// Collective. `increment` is a displacement-space field (the increment at
/// collapse); the model gives the active cells and the geometry.
/// `mass_flow_wall_fraction`: the share of the converging wall that must
/// slip for mass flow ([opening] mass_flow_wall_fraction, as for the
/// cascade's verdict).
Mechanism describe_mechanism(const HopperModel& model, const CellGraph& graph,
                             const dolfinx::fem::Function<T>& increment, const Geometry& g,
                             double mass_flow_wall_fraction = 0.5);

nlohmann::json to_json(const Mechanism& m);

} // namespace hopper
