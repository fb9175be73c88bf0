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
// cut-off on the cavity surface detaching), the mechanism's classification
// (mass flow, funnel flow, rat-hole), the flow consolidation state.
#pragma once

#include "case_config.h"
#include "hopper_model.h"
#include "plasticity/limit_analysis.h"

#include <nlohmann/json.hpp>

namespace hopper
{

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
  double gate_release_seconds = 0;
  std::vector<std::string> gate_release_log; // one line per strength factor tried
  double factor_of_safety() const { return 0.5 * (F_lo + F_hi); }
  /// The bracket's upper end is a mechanism (the collapse criterion held on
  /// its re-test); else F_hi is where Newton failed for another reason and
  /// F is not determined (docs/known_limits.md).
  bool determined() const { return below_range or search.confirmed; }
};

/// From the filled, committed plastic state: open the gate and find F.
/// The model is left in the state at F_lo (the last equilibrium).
CollapseAnalysis collapse_outlet(HopperModel& model, LinearSolver& solver,
                                 const NewtonSettings& newton, const CollapseSettings& settings,
                                 bool verbose = false);

nlohmann::json to_json(const CollapseAnalysis& a);

} // namespace hopper
