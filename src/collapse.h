// Opening as a collapse analysis ([opening] model = "collapse", with
// [model] material = "mohr_coulomb"): the gate goes, and the elastoplastic
// powder, from its filled state and with its history cohesion, either finds
// a plastic equilibrium under its own weight or does not. How far it is from
// collapse is the strength-reduction factor of safety F (Griffiths & Lane
// 1999): c and tan(phi) divided by F, F raised until no plastic equilibrium
// exists (src/plasticity/limit_analysis.h: the criterion and the bisection).
// F >= 1: what is over the outlet stands; F < 1: it collapses.
//
// The rounds after a collapse (what moved falls out, the rest is analysed
// again: rat-holing, arching over a cavity) are collapse_in_rounds, and so
// is tearing: where the powder stands, the cells of the cavity's surface
// whose stress is on the tension cut-off detach (the source's deactivation
// of cells, kept where it belongs: docs/model.md section 16).
#pragma once

#include "case_config.h"
#include "hopper_model.h"
#include "mechanism.h"
#include "plasticity/limit_analysis.h"

#include <nlohmann/json.hpp>

#include <cmath>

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
  /// reaction, halved where Newton fails, down to min_release_step; the
  /// release at an F ends when the last step (to no support) has been a
  /// mechanism from release_mechanisms different supports.
  double release_step = 0.25;
  double min_release_step = 1.0 / 64;
  int release_mechanisms = 2;
  /// psi = phi in the release and the search ([opening] flow_rule).
  bool associated = true;
  /// The yield surface's apex rounded (plasticity::MohrCoulomb::
  /// apex_rounding, [opening] apex_rounding) in the release and the search;
  /// with associated flow and the cut-off at the apex only.
  double apex_rounding = 0;
  /// The Newton damping of the release and the search ([opening]
  /// line_search; its "auto" is plasticity::line_search_for(associated):
  /// set both together).
  LineSearch line_search = LineSearch::directional;
  /// A step that stalls (Newton's iteration limit, no solver error) is
  /// tried again with the other line search before it is judged ([opening]
  /// retry_stalled_steps). Off by default: with the cap at 150 it found
  /// the same F at twice the cost (docs/numerics.md).
  bool retry_stalled_steps = false;
  /// The mechanism's mass-flow test ([opening] mass_flow_wall_fraction).
  double mass_flow_wall_fraction = 0.5;
  /// Rounds ([opening] max_rounds): where the powder over the outlet
  /// collapses in a dome or a channel, that powder falls out and the rest
  /// is analysed again, up to this many analyses (1: the first only).
  int max_rounds = 1;
  /// The relative F bracket of the rounds after the first: only their
  /// mechanism is asked for, not F to criterion.relative_bracket.
  double later_round_bracket = 0.05;
  /// Where at least this fraction of the powder fell out in the rounds, the
  /// hopper emptied: what stands after them is a residue on the walls, not
  /// an arch or a rat-hole ([opening] mass_flow_fallen_fraction).
  double emptied_fraction = 0.9;
  /// Tearing ([opening] tearing): where the powder stands at F = 1 with
  /// the gate open, the region of cells at the tension cut-off (at least
  /// kTornPointFraction of their points) that is open to the void (the
  /// outlet, fallen powder) detaches, with any piece left unsupported, and
  /// the rest is analysed again, in the same rounds (max_rounds) as a
  /// collapse, until nothing more detaches.
  bool tearing = true;
  /// How the rest is placed after a collapse ([opening]
  /// rest_after_collapse): restart (false), from zero stress with the gate
  /// closed, or, where that finds no equilibrium, and always with continue
  /// (true), from the round's equilibrium at F_lo with the fallen cells'
  /// action held as a force that the next round releases (as after a
  /// tearing). For associated flow both lead to the same limit.
  bool rest_continues = false;
  /// An arch whose bracket ends (no equilibrium) at or below this F is
  /// reported at the margin ([opening] marginal_factor, kMarginalFactor).
  double marginal_factor = kMarginalFactor;
  /// The discrete static limit beside the search ([opening] static_limit):
  /// the cone program of the same cells (src/plasticity/static_limit.h).
  bool static_limit = true;
  /// F and the mechanism from the static limit alone, with no load steps
  /// ([opening] search = "static_limit"): where its bracket (a non-dilating
  /// Coulomb wall's) holds F = 1, the Newton search decides instead.
  bool search_by_static_limit = false;
  /// The bracket's lower end, the wall's adhesion alone ([opening]
  /// static_limit_bracket): computed always where the non-dilating wall's
  /// fixed point is not taken for F; else a check of it (4 cone programs).
  bool static_limit_bracket = true;
  /// Where the static limit is the FE's own problem and the Newton search
  /// stopped short of it (static_limit_overrules), F and the verdict are
  /// the static limit's ([opening] static_limit_overrules); false: the
  /// search's, with the shortfall reported.
  bool static_limit_overrules = true;
  plasticity::CollapseCriterion criterion{.max_iterations = kCollapseNewtonCap};
};

/// The factor of safety by the discrete static limit of the powder as it
/// stands when the gate has gone: no load steps, no Newton. With fixed
/// walls and with Coulomb walls whose slip is associated it is the limit
/// the associated search approaches from below; the physical Coulomb wall
/// (slip without dilation) has only a bracket, [F_lower, F], F_lower the
/// same program with the wall's adhesion alone (docs/numerics.md, "An
/// independent F").
struct StaticLimitCheck
{
  bool computed = false;
  double F = NAN;          // with the wall's friction
  double F_lower = NAN;    // with its adhesion alone (a non-dilating Coulomb wall only)
  bool bracket() const { return std::isfinite(F_lower); }
  /// The non-dilating Coulomb wall's own F, by the fixed point on its
  /// normal traction (NAN where it did not converge, or the wall is not
  /// one): inside the bracket. A collapse solution of the non-dilating
  /// problem, not a bound: the search's path can find a lower one.
  double F_wall = NAN;
  bool non_dilating_wall = false;    // the walls are non-dilating Coulomb walls
  int wall_steps = 0;                // the fixed point's programs
  std::vector<double> wall_history;  // F of each
  bool wall_converged() const { return std::isfinite(F_wall); }
  /// The wall's dilatancy does not matter: its fixed point's F within
  /// kWallImmaterial of the associated wall's (the mechanism hardly slips
  /// along the wall). Then F is the wall's F, whatever the path.
  bool wall_immaterial() const;
  /// F where the program is the FE's own problem (fixed or frictionless
  /// walls, the associated wall, or the non-dilating wall where its
  /// dilatancy does not matter), else NAN.
  double own_F() const;
  int programs = 0, iterations = 0;
  double seconds = 0;
  std::string note;        // why it was not computed, or what it does not cover
  /// The collapse velocity (the dual at lambda = 1) of the non-dilating
  /// wall's fixed point where it converged, else of the program with the
  /// wall's associated friction: the mechanism of the discrete limit.
  std::shared_ptr<dolfinx::fem::Function<T>> mechanism;
};

/// The non-dilating wall's F is taken for F where it is within this
/// fraction of the associated wall's (StaticLimitCheck::wall_immaterial).
/// Case 1 (flow consolidation) 0.3 % (its fixed point's tolerance), the
/// shallow bin 0.005 %: there the Newton search is 0-1.7 % below it; case 1
/// with filling consolidation, whose mechanism slides along the wall,
/// 4.2 %, and the search's F is 4.7 % below the fixed point's
/// (docs/numerics.md, "The non-dilating wall's own F").
constexpr double kWallImmaterial = 0.01;

inline bool StaticLimitCheck::wall_immaterial() const
{
  return wall_converged() and F_wall >= (1 - kWallImmaterial) * F;
}

inline double StaticLimitCheck::own_F() const
{
  return !computed ? NAN : !non_dilating_wall ? F : wall_immaterial() ? F_wall : NAN;
}

/// The Newton search is short of the static limit where its F is below the
/// static limit's own by more than this (static_limit_overrules). Within it
/// the two agree to about the search's path scatter, and the search's F is
/// kept (case 1 at 80 mm: 1.0 % on M2, 2.7 % on M1; fixed walls 1.5 %; 0.5-
/// 1.6 % in 7 of the 23 trials of the four bench/arching.py rows it moved).
/// Beyond it a stall passed the search's collapse criterion: 3.7-13.6 % in
/// the other 16, most near F = 1 and on M2 with flow consolidation, where the
/// search's F(B) was not even monotonic (docs/numerics.md).
constexpr double kSearchShortfall = 0.03;

/// A cell tears when at least this fraction of its points is on the
/// tension cut-off: most of it, not a corner (one of P2's three points is
/// where a crack's tip is, not a crack through the cell).
constexpr double kTornPointFraction = 0.5;

/// A round of the analysis that ended in a collapse (the region its
/// mechanism moved fell out before the next round) or in tearing (it stood,
/// and the cells at the tension cut-off on the cavity's surface detached).
struct CollapseRound
{
  double F_lo = 0, F_hi = 0;
  bool determined = false;          // F bracketed (else only the verdict)
  bool below_range = false;         // no equilibrium even at F_min: F < F_hi
  /// The mechanism's, "local" or "funnel flow"; "tearing" for a round that
  /// stood and tore.
  std::string pattern;
  bool torn() const { return pattern == "tearing"; }
  double dome_height = 0, dome_width = 0; // m (of what fell)
  bool reaches_top = false;
  std::int64_t fallen_cells = 0;
  double fallen_area = 0;           // m^2 (of the model)
  /// How the rest was placed for the next round: "gate closed" (from zero
  /// stress, the whole weight in one step or in steps), or "held force"
  /// (where that found no equilibrium: from this round's equilibrium at
  /// F_lo, the fallen cells' action held as a force that the next round
  /// releases, as after a tearing).
  std::string rest_placed;
  StaticLimitCheck static_limit;    // of the round's powder
  /// F_lo, F_hi are the static limit's bracket (search = "static_limit"),
  /// not the Newton search's.
  bool by_static_limit = false;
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
  /// Every failed step of the last release tried was a confirmed singular
  /// tangent (a piece without stiffness), none a mechanism by the criterion.
  bool release_singular = false;
  plasticity::CollapseResult search;
  /// F and the mechanism are the static limit's (CollapseSettings::
  /// search_by_static_limit): no gate release and no Newton search ran.
  bool by_static_limit = false;
  /// Why F and the verdict are the static limit's over the Newton search's
  /// (static_limit_overrules), "" where they are not. F_lo, F_hi are then
  /// the static limit's and the mechanism its; the search's own bracket
  /// stays in search.lo, search.hi.
  std::string overruled;
  /// F (and the verdict) from the static limit: no search, or one it overruled.
  bool F_by_static_limit() const { return by_static_limit or !overruled.empty(); }
  bool associated = true;          // the flow rule it used
  double apex_rounding = 0;        // the rounding it used (0: sharp)
  /// Newton's cap per step and the retry of stalled steps it used: F is a
  /// lower bound that depends on both (docs/numerics.md).
  int newton_max_iterations = 0;
  bool retry_stalled_steps = false;
  double marginal_factor = kMarginalFactor; // CollapseSettings::marginal_factor
  double gate_release_seconds = 0;
  std::vector<std::string> gate_release_log;
  StaticLimitCheck static_limit; // one line per strength factor tried
  /// The displacement increment of the last step beyond collapse (from the
  /// last equilibrium; empty if none was recorded) and what it shows.
  std::shared_ptr<dolfinx::fem::Function<T>> mechanism_field;
  Mechanism mechanism;
  /// Per owned cell, the fraction of its points on the tension cut-off in
  /// the equilibrium at F = 1 with the gate open (tearing's input); empty
  /// where the release at F = 1 found none.
  std::vector<double> tension_cutoff_fraction;
  std::int64_t cells_at_cutoff = 0; // of them, with kTornPointFraction (all ranks)
  /// That equilibrium (the material points and the displacement): tearing
  /// goes on from it.
  plasticity::MaterialPoints::Committed state_at_strength;
  std::vector<T> displacement_at_strength;
  /// Tearing was asked for and nothing more detaches (the last round's
  /// cavity surface has no cell at the cut-off); torn_left: cells that
  /// would still tear when the rounds ran out.
  bool tearing_enabled = false;    // CollapseSettings::tearing
  bool rest_continues = false;     // CollapseSettings::rest_continues
  bool tearing_checked = false;
  std::int64_t torn_left = 0;
  int tearing_rounds() const;
  int collapse_rounds() const { return int(rounds_before.size()) - tearing_rounds(); }
  /// The rounds before this analysis (empty: this is the first): each
  /// collapsed, and the powder it moved fell out.
  std::vector<CollapseRound> rounds_before;
  double filled_area = 0;          // m^2 of powder before the first round
  double emptied_fraction = 0.9;   // CollapseSettings::emptied_fraction
  bool rounds_exhausted = false;   // it collapsed again in the last round allowed
  std::string rounds_stop;         // why no further round was analysed, if not the verdict
  /// The fallen powder's void reaches the top surface (a channel emptied).
  bool void_reaches_top() const;
  double factor_of_safety() const { return 0.5 * (F_lo + F_hi); }
  /// The bracket's upper end is a mechanism (the collapse criterion held on
  /// its re-test); else F_hi is where Newton failed for another reason and
  /// F is not determined (docs/known_limits.md).
  bool determined() const { return below_range or search.confirmed or !overruled.empty(); }
  /// The verdict is proven even where F is not: a converged plastic
  /// equilibrium with the gate open at F_lo >= 1 shows that it stands (F is
  /// then at least F_lo), a confirmed mechanism below 1 that it collapses.
  bool verdict_determined() const { return determined() or stands or release_mechanism; }
  /// 1 - (the Newton search's F) / (the static limit's own F) where the
  /// search determined F with associated flow and the static limit is the
  /// FE's own problem, else NAN (also where the static limit overruled it).
  double search_shortfall() const
  {
    const double own = static_limit.own_F();
    return by_static_limit or !associated or !search.confirmed or below_range
                   or !std::isfinite(own)
               ? NAN
               : 1 - 0.5 * (search.lo + search.hi) / own;
  }
};

/// Why the static limit's F and verdict replace the Newton search's, or ""
/// where they do not. The search's equilibria are statically admissible
/// fields of the same discrete problem, so with associated flow its F can
/// only fall below the static limit's (by a step that stalled and passed its
/// collapse criterion), never rise above it. The static limit decides
/// where it is the FE's own problem (StaticLimitCheck::own_F) and
/// - the search's F is more than kSearchShortfall below it, or
/// - the search says it collapses (no equilibrium at F = 1: a bracket
///   that straddles 1 included) and the static limit that it stands, or
/// - the search did not determine F (Newton failed without a mechanism);
/// and, for the non-dilating wall whose dilatancy matters, where the
/// bracket [adhesion alone, associated friction] lies above 1 and the
/// search says it collapses (the bracket's ends are bounds: Radenkovic).
std::string static_limit_overrules(const CollapseAnalysis& a);

/// From the filled, committed plastic state: open the gate and find F,
/// and describe the mechanism (the hopper's geometry `g` for its walls).
/// The model is left in the state at F_lo (the last equilibrium).
CollapseAnalysis collapse_outlet(HopperModel& model, LinearSolver& solver,
                                 const NewtonSettings& newton, const Geometry& g,
                                 const CollapseSettings& settings = {}, bool verbose = false);

/// The static limit of the model's powder with the gate open (the model's
/// current active cells, cohesion and density).
StaticLimitCheck static_limit_check(const HopperModel& model, bool verbose = false,
                                    bool bracket = true);

/// The factor of safety of the first round (the powder over the outlet as
/// filled), as a critical width is found from: F where it is determined,
/// F_lo where only the verdict is (then `lower_bound`), NaN where neither.
double first_round_factor(const CollapseAnalysis& a, bool& lower_bound);
/// Whether that F is the static limit's (no search, or one it overruled).
bool first_round_by_static_limit(const CollapseAnalysis& a);

/// collapse_outlet in rounds (settings.max_rounds): while the powder over
/// the outlet collapses with a mechanism that does not take the whole
/// hopper (a dome, or a funnel-flow channel), the cells it moves fall out
/// (are deactivated); while it stands and cells tear (settings.tearing),
/// the torn ones fall out. The rest, with its filled history, its stress
/// from zero and the gate closed, is analysed again. Returns the last
/// round's analysis with the rounds before it. The model is left in that
/// round's state.
CollapseAnalysis collapse_in_rounds(HopperModel& model, LinearSolver& solver,
                                    const NewtonSettings& newton, const Geometry& g,
                                    const CollapseSettings& settings = {});

/// The verdict of a collapse analysis: "arching" (it stands, F >= 1, at
/// once or after domes fell out), "rat-holing" (it stands after a channel
/// to the top fell out), "mass flow" / "funnel flow" (it collapses and the
/// mechanism says which), "flow" (it collapses over the outlet in a dome,
/// and the rounds ran out or what follows is not determined), or
/// "undetermined" (not even the first round's verdict is proven); and why.
struct CollapseVerdict
{
  std::string outcome, why;
};
CollapseVerdict collapse_verdict(const CollapseAnalysis& a);

nlohmann::json to_json(const CollapseAnalysis& a);
nlohmann::json to_json(const StaticLimitCheck& r);

} // namespace hopper
