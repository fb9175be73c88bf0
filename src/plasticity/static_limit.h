// The discrete static limit of a finite-element body: the largest multiple
// lambda of its load that a stress field in equilibrium with it, inside the
// Mohr-Coulomb cone at every material point, can carry,
//
//     max lambda  such that  int sigma . e(v) dx = lambda f(v)   for all v,
//                            sigma_p in K(c_p, phi_p)           at every point p,
//
// with the FE's own displacement space, points and weights (the integral is
// the forms' quadrature). In plane strain with associated flow the cone is
//     sqrt((sxx - syy)^2 + 4 sxy^2) <= 2 c cos(phi) - (sxx + syy) sin(phi),
// whatever sigma_zz: the limit the elastoplastic search (limit_analysis.h)
// approaches from below by load steps, here without load steps, Newton or a
// path. It is the lower-bound theorem for the finite system, and its dual
// is the collapse mechanism (a velocity field v with f(v) = 1).
//
// Solved as a second-order cone program by a primal-dual interior-point
// method (Mehrotra's predictor-corrector, Nesterov-Todd scaling;
// second_order_cone.h). With the stresses eliminated, its Newton system is
// the FE's stiffness form with a "tangent" per point,
//     M = sum_p w_p^2 B_p' H_p^-1 B_p,   H_p = G_p' W_p^-2 G_p,
// (forms: int e(v) . C e(du) dx with C = w_p H_p^-1), symmetric positive
// definite, one factorisation per iteration: a cone program costs a few
// tens of linear solves of the size of one Newton iteration.
//
// The factor of safety by strength reduction (c/F, tan(phi)/F) is where
// lambda(F) = 1, found by the secant on log lambda against log F.
#pragma once

#include "newton_solver.h"

#include <dolfinx/fem/Expression.h>
#include <dolfinx/fem/Form.h>
#include <dolfinx/fem/Function.h>
#include <dolfinx/fem/FunctionSpace.h>
#include <dolfinx/la/Vector.h>
#include <dolfinx/la/petsc.h>

#include <array>
#include <memory>
#include <string>
#include <vector>

namespace hopper::plasticity
{
class PlasticProblem;

/// What the cone program needs of a discretised body: its equilibrium
/// operator as forms on the FE's material points (DG0 / DG1 point-state
/// coefficients, forms/plasticity.py), its supports and its load.
struct DiscreteBody
{
  std::shared_ptr<const dolfinx::fem::FunctionSpace> V;
  /// The owned cells that hold material (the forms integrate exactly these):
  /// their points are the cone program's.
  std::vector<std::int32_t> cells;
  /// The supports: the dofs these conditions hold (their values are not used).
  BCs supports;
  /// int s . e4(v) dx with the stress coefficient `stress` (s = (sxx, syy,
  /// szz, sxy) at the points), no load.
  std::shared_ptr<dolfinx::fem::Form<T>> internal_force;
  std::shared_ptr<dolfinx::fem::Function<T>> stress;
  /// int e4(v) . C e4(du) dx with the 16-component coefficient `tangent`.
  std::shared_ptr<dolfinx::fem::Form<T>> stiffness;
  std::shared_ptr<dolfinx::fem::Function<T>> tangent;
  /// e4(velocity) = (exx, eyy, 0, gamma_xy) at the points.
  std::shared_ptr<dolfinx::fem::Expression<T>> strain;
  std::shared_ptr<dolfinx::fem::Function<T>> velocity;
  /// The load at lambda = 1, assembled on V (before the supports).
  std::vector<T> load;
  /// Coulomb walls, whose tractions are unknowns of the cone program:
  /// t_n <= 0 and |t_t| <= a_w - mu t_n at the three Gauss points of each
  /// facet (local exterior facets of owned cells; the wall's rule of degree
  /// 4 for P2, as the FE's Nitsche terms). mu = 0 without adhesion is the
  /// frictionless unilateral wall (t_t = 0). Empty: no such walls.
  std::vector<std::int32_t> wall_facets;
  double wall_friction = 0;   // mu
  double wall_adhesion = 0;   // a_w (Pa)
};

/// The linear solver of the interior point (for LinearSolver): MUMPS's
/// Cholesky (M is symmetric positive definite; 12 % faster than its LU on
/// the slope) without its null-pivot detection, which takes the small
/// pivots of the scaled system near the optimum for zero ones.
std::vector<std::pair<std::string, std::string>> static_limit_solver_options();

/// The body of a PlasticProblem (forms/plasticity.py): its space, its
/// Dirichlet conditions as supports, its own weight `unit_weight` (N/m^3,
/// along -y) as the load.
DiscreteBody plasticity_body(const PlasticProblem& problem, double unit_weight);

struct ConeProgramSettings
{
  /// Relative primal residual, and dual residual (relative to the cost's
  /// norm, 1), at the optimum.
  double tolerance = 1e-8;
  double dual_tolerance = 1e-6;
  /// Relative gap at the optimum: lambda <= optimum <= lambda (1 + this),
  /// up to the residuals: a tenth of the secant's tolerance on lambda.
  /// (1e-6 gives F to 6 digits the same on case 1, M2, in 8 % more
  /// iterations; 1e-9 the slope's F to 5 digits in 1.2-1.5 times them.)
  double gap_tolerance = 1e-5;
  int max_iterations = 100;
  /// Each step goes this fraction of the way to the cones' boundary.
  double step_fraction = 0.99;
  bool verbose = false;    // one line per iteration on stdout (rank 0)
  /// Start from the last program's iterate at a moderate gap (its strength
  /// is another F's) instead of the cold start.
  bool warm_start = false;
};

struct ConeProgramResult
{
  double lambda = 0;       // the load factor (the primal objective)
  double upper = 0;        // the dual objective: lambda <= upper
  bool optimal = false;
  int iterations = 0;
  double seconds = 0;
  /// Why it stopped when not optimal, or "the best iterate (k, gap g)"
  /// where the end game lost the residuals and an earlier iterate was kept.
  std::string message;
};

struct StrengthReductionResult
{
  double F = 0;            // lambda(F) = 1
  bool converged = false;
  int programs = 0;        // cone programs solved
  int iterations = 0;      // interior-point iterations over them
  double seconds = 0;
  std::vector<std::pair<double, double>> history;  // (F, lambda(F))
  /// The non-dilating wall's fixed point: its steps (one cone program
  /// each) and the F each was solved at.
  int wall_steps = 0;
  std::vector<double> wall_history;
};

class StaticLimit
{
public:
  /// `cohesion` and `phi` per local cell (as the mesh numbers them; read
  /// for the body's cells), phi > 0 there (the cone is then a proper
  /// one in the stresses; Tresca, phi = 0, leaves the mean stress free and is
  /// not supported). `stress_scale`: the stresses are solved for in this
  /// unit, for the interior point's scaling; 0: the body's mean unit weight
  /// times its height (rho g H).
  StaticLimit(DiscreteBody body, std::vector<double> cohesion, std::vector<double> phi,
              double stress_scale, LinearSolver& solver);
  ~StaticLimit();
  StaticLimit(const StaticLimit&) = delete;
  StaticLimit& operator=(const StaticLimit&) = delete;

  /// lambda for the strength divided by F: c/F, tan(phi)/F.
  ConeProgramResult load_factor(double F, const ConeProgramSettings& settings = {});
  /// F with lambda(F) = 1 to |lambda - 1| <= tol, by the secant from
  /// F_start (a guess of F: one cone program fewer where it is close).
  /// Each program starts warm from the last one's kept iterate where this
  /// object has one (after the fixed point below it has none).
  StrengthReductionResult factor_of_safety(double tol = 1e-4,
                                           const ConeProgramSettings& settings = {},
                                           double F_start = 1);

  /// F for the non-dilating Coulomb wall, the FE's Nitsche wall: it slips
  /// where |t_t| = a_w - mu t_n, along the wall only. That law is not a
  /// cone program's (its slip is not normal to its cone, which would open
  /// the wall by mu |slip|), so F is found by a fixed point on the wall's
  /// normal traction: each step is one cone program with the Tresca wall
  /// |t_t| <= a_w - mu t_n^k (t_n^k relaxed towards the last program's),
  /// whose slip is tangential, and F then moves along lambda's last secant
  /// slope to lambda = 1. It stops where neither that move nor F's change
  /// from the last program is more than F_tol (relative; the fixed point's
  /// F wanders by 0.2 % where the wall hardly slips, by 2 % where the
  /// mechanism slides along it). The first t_n is this object's last
  /// program's (call factor_of_safety first: the associated wall's), or 0.
  /// At the fixed point the stress field satisfies the Coulomb wall and the
  /// mechanism its non-dilating slip: a collapse solution, inside the
  /// bracket [adhesion alone, associated friction], but not a bound (a
  /// non-associated problem can have several).
  StrengthReductionResult factor_of_safety_non_dilating_wall(
      const ConeProgramSettings& settings = {}, double F_start = 1, double F_tol = 5e-3,
      int max_programs = 12);

  /// The collapse mechanism of the last cone program: the velocity field
  /// (its dual) with f(v) = 1, zero where the body stands still.
  std::shared_ptr<dolfinx::fem::Function<T>> mechanism() const { return _mechanism; }
  /// Material points (owned).
  std::size_t num_points() const { return _weights.size(); }

private:
  class Workspace;
  class Program;  // one cone program (cone_program.h, cone_program.cpp)
  /// lambda(F), with a cold retry where a warm program fails (F may move
  /// 1 % on); counted in r.
  double lambda_at(double& F, const ConeProgramSettings& settings, StrengthReductionResult& r);
  /// A program's iterate kept for the next program's warm start.
  struct Iterate
  {
    std::vector<double> sig, s, z, tw, sw, zw, y;
    double lambda = 0;
    bool valid = false;
  };
  DiscreteBody _body;
  std::vector<double> _cohesion, _phi;  // per owned cell
  double _S;
  LinearSolver& _solver;
  int _npts = 1;
  std::int32_t _local_cells = 0;        // owned and ghost
  std::vector<double> _vinv, _weights;  // point-value inverse; w_p per point of the body's cells
  struct WallPoint
  {
    std::array<std::int32_t, 3> dofs;   // P2 block dofs along the facet: its ends, its middle
    std::array<double, 3> N;            // their shape functions at the point
    std::array<double, 2> n, t;         // outward normal, tangent
    double w;                           // Gauss weight x facet length
  };
  std::vector<WallPoint> _wall;
  int _wall_vars = 0, _wall_cones = 0;  // per wall point: (t_n[, t_t]); linear cones
  std::vector<std::int32_t> _support_dofs;  // owned and ghost dofs held
  std::shared_ptr<dolfinx::fem::Function<T>> _mechanism;
  /// The Tresca wall's bound a_w - mu t_n^k per wall point (Pa) while the
  /// non-dilating fixed point runs (else empty: the Coulomb cone), and t_n
  /// of the last program's solution (Pa).
  std::vector<double> _slip_bound, _wall_normal;
  /// d log lambda / d log F of the last secant (a first guess before one).
  double _slope = -1 / 0.7;
  std::unique_ptr<Workspace> _work;
  Iterate _warm;
};

} // namespace hopper::plasticity
