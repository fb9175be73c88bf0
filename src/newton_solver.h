// Newton's method for F(u; v) = 0 on forms from FFCx, with PETSc linear
// solves. One class for every equilibrium solve of the tool: linear problems
// converge in one step (the second residual proves it), the semismooth
// Nitsche contact problems in a few, helped by a backtracking line search.
//
// Why not nls::petsc::NewtonSolver: in DOLFINx 0.5.2 its relative tolerance
// is measured against the first increment and never reset, and it has no
// line search (docs/numerics.md). Here convergence is ||F(u)|| <= rtol ||F(0)||:
// the residual relative to the load (the body force vector).
#pragma once

#include <dolfinx/fem/DirichletBC.h>
#include <dolfinx/fem/Form.h>
#include <dolfinx/fem/Function.h>
#include <dolfinx/la/Vector.h>
#include <dolfinx/la/petsc.h>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace hopper
{

using T = double;
using BCs = std::vector<std::shared_ptr<const dolfinx::fem::DirichletBC<T>>>;

/// A PETSc KSP configured from options under a prefix, reusable across
/// problems (so the choice of solver is made once, by the case).
class LinearSolver
{
public:
  /// `options`: PETSc options without the leading dash and prefix, e.g.
  /// {"ksp_type", "preonly"}; they are set under "-<prefix>".
  LinearSolver(MPI_Comm comm, const std::string& prefix,
               const std::vector<std::pair<std::string, std::string>>& options);

  /// Solve A x = b. Checks the true residual (a factorisation can fail
  /// silently, docs/numerics.md) and throws LinearSolveError (src/errors.h)
  /// if the solve failed or is inaccurate, saying whether the factorisation
  /// found the matrix singular.
  void solve(Mat A, Vec x, Vec b);

  KSP ksp() const { return _solver.ksp(); }
  std::string description() const;

private:
  dolfinx::la::petsc::KrylovSolver _solver;
  Mat _last_operator = nullptr;
};

/// How a Newton step is damped.
enum class LineSearch
{
  /// Backtracking on ||F||: the first of 1, 1/2, ... that lowers it, else
  /// the best one tried.
  residual,
  /// Along the step, the zero of the residual's component on it
  /// (du . F(u - alpha du), the energy's slope where F is a gradient):
  /// lets the iterate follow a soft direction (a mechanism near a limit
  /// load) where ||F|| rises on the way (Crisfield 1991, section 9.3).
  directional,
};

struct LineSearchStep
{
  double alpha, norm; // the step taken and ||F|| there; NaN: none
};
/// The directional line search along a Newton step du (u(alpha) = u0 -
/// alpha du): g0 = du . F(u0) (> 0 for a descent direction, else NaN is
/// returned and nothing tried); trial(alpha) sets u(alpha) and returns
/// (||F||, du . F) there. Accepts |g| <= g0/2, by secant extrapolation
/// (alpha up to 16) and regula falsi, at most max_evaluations + 1 trials,
/// else the best; u is left at the step taken.
LineSearchStep directional_line_search(
    double g0, const std::function<std::pair<double, double>(double)>& trial,
    int max_evaluations);

struct NewtonSettings
{
  double rtol = 1e-9;        // ||F|| <= rtol ||F(0)||
  int max_iterations = 50;
  int max_backtracks = 8;    // step 1, 1/2, ... 1/2^8
  /// HopperModel::solve: retry a failed solve with the wall friction ramped
  /// up (a cycling stick/slip set), and with plasticity from the elastic
  /// predictor. Off in a collapse search, where not converging is the
  /// answer looked for.
  bool fallbacks = true;
  LineSearch line_search = LineSearch::residual;
};

struct NewtonReport
{
  bool converged = false;
  int iterations = 0;               // Jacobian solves
  std::vector<double> residuals;    // ||F|| before each solve, and the last
  double reference_norm = 0;        // max(||F(0)||, ||F(u_start)||)
  std::string message;              // why it stopped, if not converged
  bool non_finite = false;          // stopped on a NaN/Inf residual: never physics
  bool iteration_limit = false;     // stopped at max_iterations (e.g. cycling)
  /// The tangent is singular: its factorisation found null pivots and the
  /// true residual confirms that the Newton system has no solution (a free
  /// rigid mode). The only failure that may mean "no equilibrium".
  bool singular = false;
  bool linear_solver_failed = false; // any other failed linear solve: never physics
  /// The failed linear solve ran but was inaccurate (a true residual was
  /// measured): an ill-conditioned tangent, as along a plastic mechanism;
  /// not a PETSc error. (Counted in linear_solver_failed or singular too.)
  bool poor_solution = false;
  int regularised_iterations = 0;    // solved with the fallback tangent
};

/// F(u; v) = 0 with Dirichlet conditions. The Jacobian's sparsity follows
/// J's integration domains (e.g. active cells only); `extra_diagonal` lists
/// dof blocks no integral touches (e.g. inactive cells' dofs), which must be
/// pinned by a Dirichlet condition in `bcs`.
class NonlinearProblem
{
public:
  NonlinearProblem(std::shared_ptr<const dolfinx::fem::Form<T>> F,
                   std::shared_ptr<const dolfinx::fem::Form<T>> J,
                   std::shared_ptr<dolfinx::fem::Function<T>> u, BCs bcs,
                   const std::vector<std::int32_t>& extra_diagonal = {});
  ~NonlinearProblem();
  NonlinearProblem(const NonlinearProblem&) = delete;
  NonlinearProblem& operator=(const NonlinearProblem&) = delete;

  /// Newton from the current u (Dirichlet values are imposed on u first).
  NewtonReport solve(LinearSolver& solver, const NewtonSettings& settings);

  /// F(u; v) assembled without boundary conditions: at constrained dofs
  /// these are the reactions (force of the support on the body).
  const dolfinx::la::Vector<T>& raw_residual();

  /// Coefficients that follow u (an elastoplastic state): `update` is called
  /// before every residual assembly, with u's ghost values current, and
  /// writes what F and J read. It may throw std::invalid_argument for a
  /// state that cannot be evaluated (a non-finite trial stress): the
  /// residual is then NaN.
  void set_state_update(std::function<void()> update) { _state_update = std::move(update); }
  /// The load alone, L(v) (F(u; v) = internal(u; v) - L(v)): its norm is
  /// the reference of the relative tolerance. Without it F(0) is used,
  /// which is -L for the elastic forms but not when F depends on a state.
  void set_load(std::shared_ptr<const dolfinx::fem::Form<T>> load) { _load = std::move(load); }
  /// A nodal force on the body (owned entries of a vector laid out as u's),
  /// added to the load: a support replaced by its reaction, to be released
  /// gradually. Empty: none.
  void set_nodal_force(std::vector<T> force) { _nodal_force = std::move(force); }
  /// A singular tangent that is not a singular problem (a perfectly
  /// plastic point at the apex of its yield surface has no stiffness at
  /// all): `regularise` rewrites the tangent coefficients to a regular one
  /// (e.g. blended with the elastic tangent) for one retry of the solve;
  /// the next residual evaluation restores the consistent tangent.
  void set_tangent_fallback(std::function<void()> regularise)
  {
    _tangent_fallback = std::move(regularise);
  }

private:
  double assemble_residual();  // with BC rows, returns ||F||
  void assemble_jacobian();

  std::shared_ptr<const dolfinx::fem::Form<T>> _F, _J, _load;
  std::function<void()> _state_update, _tangent_fallback;
  std::vector<T> _nodal_force;
  std::shared_ptr<dolfinx::fem::Function<T>> _u;
  BCs _bcs;
  dolfinx::la::Vector<T> _b, _du, _u_trial;
  Vec _b_petsc = nullptr, _du_petsc = nullptr;
  dolfinx::la::petsc::Matrix _A;
};

} // namespace hopper
