// The flow consolidation of the collapse analysis ([opening] consolidation
// = "flow"; docs/model.md section 15): the powder has been flowing before
// the outlet was closed and opened again, so its strength follows the
// consolidation of steady flow, not that of the filling. That is the state
// Jenike's B_min assumes, and the only one to compare it with.
//
// In the converging section the major consolidation stress of flow is
// that of Jenike's radial stress field (src/analytic/radial_stress_field.h):
//     s1 = rho g r s(theta) (1 + sin(delta)),
// r the distance from the wedge's virtual apex, theta the angle from the
// axis, s the field's stress function and rho the cell's filled density.
// The straight section keeps the filling's history: the arch forms over
// the outlet, where the radial field holds; above the transition the flow
// stress is not radial (Jenike's switch), and the filling's s1 there is
// the larger one for a strength above the arch anyway.
#pragma once

#include "analytic/radial_stress_field.h"
#include "case_config.h"
#include "hopper_model.h"
#include "powder_laws.h"

#include <nlohmann/json.hpp>

namespace hopper
{

struct FlowConsolidation
{
  analytic::RadialFieldSolution field;
  std::int64_t cells = 0;                 // converging-section cells set
  double s1_min = 0, s1_max = 0;          // Pa, of those cells
  double cohesion_min = 0, cohesion_max = 0;
  /// Area-weighted mean s1 over the outlet region of the arch theory
  /// (|x| <= B/2, y <= B/2), flow and filling.
  double s1_outlet_flow = 0, s1_outlet_filling = 0;
};

/// Jenike's plane radial field for the case's delta, phi_w and half angle.
/// Throws InputError if it does not exist (it says why): called before the
/// filling, so that bad input keeps nothing.
analytic::RadialFieldSolution flow_field(const Case& c);

/// Collective: the converging section's history and cohesion replaced.
FlowConsolidation apply_flow_consolidation(HopperModel& model, PowderLaws& laws, const Case& c);

nlohmann::json to_json(const FlowConsolidation& f);

} // namespace hopper
