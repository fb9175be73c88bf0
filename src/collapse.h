// Opening as a collapse analysis ([opening] model = "collapse", with
// [model] material = "mohr_coulomb"): the gate goes, and the elastoplastic
// powder, from its filled state and with its history cohesion, either finds
// a plastic equilibrium under its own weight or does not. How far it is from
// collapse is the strength-reduction factor of safety F (Griffiths & Lane
// 1999): c and tan(phi) divided by F, F raised until no plastic equilibrium
// exists (src/plasticity/limit_analysis.h: the criterion and the bisection).
// F >= 1: what is over the outlet stands; F < 1: it collapses.
//
// Not built yet (docs/known_limits.md): tearing (cells at the tension
// cut-off on the cavity surface detaching) and rat-holing (the channel
// emptied and the remainder analysed again).
#pragma once

#include "case_config.h"
#include "hopper_model.h"
#include "mechanism.h"
#include "plasticity/limit_analysis.h"

#include <nlohmann/json.hpp>

namespace hopper
{
/// The loosest equilibrium tolerance of the collapse analysis's solves.
constexpr double kCollapseRtol = 1e-8;

struct CollapseSettings
{
  /// Smallest factor tried when the powder does not stand at F = 1 (the
  /// strength is then multiplied by up to 1/F_min).
  double F_min = 0.1;
  double step = 0.25;              // first increments of F above the start
  /// The gate's support is released in steps of this fraction of its
  /// reaction, halved where Newton fails, down to min_release_step.
  double release_step = 0.25;
  double min_release_step = 1.0 / 64;
  /// psi = phi in the release and the search ([opening] flow_rule).
  bool associated = true;
  /// The mechanism's mass-flow test ([opening] mass_flow_wall_fraction).
  double mass_flow_wall_fraction = 0.5;
  plasticity::CollapseCriterion criterion;
};

struct CollapseAnalysis
{
  bool stands = false;             // a plastic equilibrium with the gate open at F = 1
  double F_lo = 0, F_hi = 0;       // equilibrium at F_lo, none at F_hi
  bool below_range = false;        // no equilibrium even at F_min: F < F_min
  /// Releasing the gate at F = 1 met a mechanism (the collapse criterion
  /// held on a failed release step): it collapses, even where the search
  /// below F = 1 does not determine F.
  bool release_mechanism = false;
  plasticity::CollapseResult search;
  bool associated = true;          // the flow rule it used
  double gate_release_seconds = 0;
  std::vector<std::string> gate_release_log; // one line per strength factor tried
  /// The displacement increment of the last step beyond collapse (from the
  /// last equilibrium; empty if none was recorded) and what it shows.
  std::shared_ptr<dolfinx::fem::Function<T>> mechanism_field;
  Mechanism mechanism;
  double factor_of_safety() const { return 0.5 * (F_lo + F_hi); }
  /// The bracket's upper end is a mechanism (the collapse criterion held on
  /// its re-test); else F_hi is where Newton failed for another reason and
  /// F is not determined (docs/known_limits.md).
  bool determined() const { return below_range or search.confirmed; }
  /// The verdict is proven even where F is not: a converged plastic
  /// equilibrium with the gate open at F_lo >= 1 shows that it stands (F is
  /// then at least F_lo), a confirmed mechanism below 1 that it collapses.
  bool verdict_determined() const { return determined() or stands or release_mechanism; }
};

/// From the filled, committed plastic state: open the gate and find F,
/// and describe the mechanism (the hopper's geometry `g` for its walls).
/// The model is left in the state at F_lo (the last equilibrium).
CollapseAnalysis collapse_outlet(HopperModel& model, LinearSolver& solver,
                                 const NewtonSettings& newton, const Geometry& g,
                                 const CollapseSettings& settings = {}, bool verbose = false);

/// The verdict of a collapse analysis: "arching" (it stands, F >= 1),
/// "mass flow" / "funnel flow" (it collapses and the mechanism says which),
/// "flow" (it collapses over the outlet and the mechanism stays local: what
/// follows the first dome is not analysed), or "undetermined"; and why.
struct CollapseVerdict
{
  std::string outcome, why;
};
CollapseVerdict collapse_verdict(const CollapseAnalysis& a);

nlohmann::json to_json(const CollapseAnalysis& a);

} // namespace hopper
