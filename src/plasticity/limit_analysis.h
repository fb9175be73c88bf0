// Limit loads with the elastoplastic FE solver (plastic_problem.h): the
// published benchmarks (Prandtl's footing, the vertical cut, Griffiths &
// Lane's slope) and the collapse search they share.
//
// "No equilibrium" (the collapse criterion, solver independent in that it
// looks at the mechanism, not at why Newton stopped): a load step from the
// last converged state is BEYOND COLLAPSE when
//   (a) Newton (full consistent tangent, backtracking line search) does not
//       reach ||R|| <= rtol max(||F_ext||, ||reactions||) in
//       CollapseCriterion::max_iterations iterations, or the tangent is
//       singular (confirmed by the factorisation and the true residual);
//       or a linear solve is inaccurate (||Ax - b|| > 1e-6 ||b||: the
//       tangent is ill-conditioned, as it becomes along a mechanism);
//       a NaN or a PETSc error in the solve is never "collapse";
//   (b) the plastic mechanism is developed: at least min_plastic_fraction
//       of the material points yield in the last iterate, and
//   (c) the displacements run away: the incremental compliance of the step
//       relative to the secant compliance of the history,
//         (max|u - u_n| / max|u_n|) / (|p - p_n| / p_n)
//       (u the last iterate, p_n the parameter of the converged state), is
//       at least runaway_factor (~1 for an elastic response, unbounded
//       along a mechanism): the body has lost most of its stiffness.
// A failed step that misses (b) or (c) is a solver failure: it is retried
// from the converged state in two half increments (recursively,
// CollapseCriterion::substep_depth levels); if those fail too it is counted
// in CollapseResult::unclassified.
// The limit is then bracketed by bisection on the load parameter: lo is the
// largest value with equilibrium (a converged, committed state), hi the
// smallest beyond collapse; every trial starts from the state at lo (warm
// start, incremental plasticity).
// Confirmation: (c) is judged on an UNCONVERGED iterate, which can wander
// along a soft direction (on the psi = 0 slope, ratios up to 1e7 were seen
// at steps that converge when taken in smaller increments). So hi is
// re-tested from the final lo (an increment of relative_bracket); if that
// converges the bracket was false (CollapseResult::false_brackets) and the
// search continues upwards; CollapseResult::confirmed: the final re-test
// was beyond collapse. (Where the last bisection step was the failure, hi
// was already tried from the final lo: that attempt is the re-test, and it
// is not repeated.)
// Second confirmation, on converged states only (the displacement-strength
// curve going vertical, Griffiths & Lane 1999 fig. 5): when the final
// re-test fails without being judged a mechanism (non-associated flow near
// the limit: Newton stalls with |R| ~ 1 and an iterate that has not run
// away yet), the bracket is still a mechanism if a CONVERGED step within
// CollapseCriterion::path_window below the final lo had an incremental
// compliance of at least runaway_factor times the secant one: the body
// was already losing its stiffness on the equilibrium branch
// (CollapseResult::confirmed_by_path).
#pragma once

#include "plasticity/plastic_problem.h"
#include "plasticity/static_limit.h"

#include <cmath>
#include <functional>
#include <string>
#include <vector>

namespace hopper::plasticity
{

// --- Meshes (structured triangles, mapped; right diagonals) ---------------

/// Half model of a strip footing of half-width b: x in [0, L] (x = 0 the
/// symmetry line), y in [-D, 0] (y = 0 the ground surface). nx cells along
/// x, nx1 of them under the footing, ny along y; graded (power `grading`)
/// towards the footing edge (b, 0); a grid line at x = b.
std::shared_ptr<dolfinx::mesh::Mesh> footing_mesh(MPI_Comm comm, double b, double L,
                                                  double D, int nx, int nx1, int ny,
                                                  double grading);
/// Rectangle [0, L] x [0, H], graded (power `grading`) towards x = 0.
std::shared_ptr<dolfinx::mesh::Mesh> cut_mesh(MPI_Comm comm, double L, double H, int nx,
                                              int ny, double grading);
/// The slope body: crest y = H for x in [0, crest], slope face down to the
/// toe (crest + s H, 0) (s = horizontal:vertical), base y = 0.
std::shared_ptr<dolfinx::mesh::Mesh> slope_mesh(MPI_Comm comm, double H, double crest,
                                                double s, int nx, int ny);

// --- Collapse search ---------------------------------------------------------

struct CollapseCriterion
{
  int max_iterations = 40;
  double min_plastic_fraction = 0.01;
  double runaway_factor = 10.0;
  int substep_depth = 2;            // retries of a non-mechanism failure in half steps
  double relative_bracket = 0.005;  // stop when (hi - lo) <= this x lo
  /// Re-test hi from the final lo (a small increment): a converged re-test
  /// means the bracket sat at a premature Newton failure, and the search
  /// continues upwards (at most this many times).
  int confirmations = 6;
  /// Converged steps with p >= (1 - path_window) lo count for the
  /// confirmation by the converged path.
  double path_window = 0.05;
};

struct CollapseResult
{
  double lo = 0, hi = 0;         // equilibrium at lo, none at hi
  int steps = 0;                 // solves (converged or not)
  int converged_steps = 0;
  int newton_iterations = 0;     // over converged steps
  int max_newton_converged = 0;  // most iterations of a converged step
  int unclassified = 0;          // failures that were not a mechanism
  int false_brackets = 0;        // hi re-tested from the final lo converged
  bool confirmed = false;        // the final hi, re-tested from lo, is a mechanism
  /// ... or it failed, and a converged step just below lo lost its
  /// stiffness (see the header comment); implies confirmed.
  bool confirmed_by_path = false;
  /// Largest compliance ratio of a converged step (p_start, p], and the
  /// p at which it was seen.
  double path_compliance = 0, path_compliance_at = 0;
  std::vector<std::string> log;  // one line per step
  double seconds = 0;
  double value() const { return 0.5 * (lo + hi); }
};

/// Collapse search on a load parameter: `apply(p)` sets the load (or
/// strength) for parameter p; the parameter increases from `start` by
/// `step` until a step is beyond collapse, then bisection. Where `waypoint`
/// lies above start, the increasing steps land on it, and `on_commit(p)`
/// is called after every converged step (the state at p is committed).
CollapseResult find_collapse(IncrementalProblem& problem, LinearSolver& solver,
                             const std::function<void(double)>& apply, double start,
                             double step, const StepSettings& settings,
                             const CollapseCriterion& criterion, double waypoint = NAN,
                             const std::function<void(double)>& on_commit = {});

// --- Benchmarks ---------------------------------------------------------------

/// Mesh level: n = 1, 2, 3 ... (cells scale with n in each direction).
struct FootingResult
{
  double q_over_c = 0;         // footing pressure at the last displacement / c
  double q_over_c_before = 0;  // ... at 80 % of it (plateau check)
  std::vector<std::pair<double, double>> curve;  // (settlement / b, q / c)
  int cells = 0, dofs = 0;
  int steps = 0, newton_iterations = 0, max_newton = 0;
  std::vector<double> residual_history;  // of the last step (relative)
  double seconds = 0;
};
/// Prandtl: smooth rigid footing (u_y prescribed on 0 <= x <= b, u_x free),
/// weightless Tresca soil (phi = psi = 0, c = 1, E = 1000 c, nu = 0.3).
FootingResult prandtl_footing(int degree, int level, bool verbose = false);

/// Vertical cut, Tresca (c = 1, H = 1, E = 1000, nu = 0.3), rough rigid base
/// at the toe, roller at x = L = 2 H: the stability number gamma H_c / c.
CollapseResult vertical_cut(int degree, int level, bool verbose = false);

/// Griffiths & Lane (1999) 2:1 slope, phi = 20 deg, psi = 0,
/// c / (gamma H) = 0.05, no foundation layer (rigid rough base at the toe):
/// the strength-reduction factor of safety.
/// associated: psi = phi (both reduced) instead of psi = 0; then
/// apex_rounding (MohrCoulomb::apex_rounding) rounds the apex.
CollapseResult slope_factor_of_safety(int degree, int level, bool verbose = false,
                                      bool associated = false, double apex_rounding = 0);

/// The same slope's factor of safety (psi = phi) by the discrete static
/// limit on the same mesh and points (static_limit.h): no load steps, no
/// Newton. It is the limit the associated search approaches. `then`, if
/// given, is called with the cone program and the result (tests solve it
/// again there).
StrengthReductionResult slope_static_limit(
    int degree, int level, bool verbose = false,
    const std::function<void(StaticLimit&, const StrengthReductionResult&)>& then = {});

} // namespace hopper::plasticity
