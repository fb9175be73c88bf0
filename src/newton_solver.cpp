#include "newton_solver.h"
#include "errors.h"

#include <dolfinx/common/Timer.h>
#include <dolfinx/fem/assembler.h>
#include <dolfinx/fem/petsc.h>
#include <dolfinx/fem/utils.h>
#include <petscksp.h>
#include <petscmat.h>
#include <fmt/format.h>

#include <cmath>
#include <tuple>
#include <sstream>

namespace hopper
{

namespace dl = dolfinx;

/// A linear solve is accepted when ||A x - b|| <= this x ||b||.
constexpr double kLinearResidualTolerance = 1e-6;
/// MUMPS's null-pivot threshold CNTL(3), relative to the matrix norm (why:
/// LinearSolver's constructor).
constexpr double kNullPivotThreshold = 1e-12;

namespace
{
/// The preconditioner is a direct factorisation (LU or Cholesky).
bool is_factorisation(PC pc)
{
  PetscBool is_factor = PETSC_FALSE;
  PetscObjectTypeCompareAny(reinterpret_cast<PetscObject>(pc), &is_factor, PCLU, PCCHOLESKY, "");
  return is_factor;
}
} // namespace

LinearSolver::LinearSolver(
    MPI_Comm comm, const std::string& prefix,
    const std::vector<std::pair<std::string, std::string>>& options)
    : _solver(comm)
{
  // The case file's options, unless the command line gave the same key.
  auto set_default = [&](const std::string& key, const std::string& value)
  {
    const std::string name = "-" + prefix + key;
    PetscBool given = PETSC_FALSE;
    PetscOptionsHasName(nullptr, nullptr, name.c_str(), &given);
    if (!given)
      PetscOptionsSetValue(nullptr, name.c_str(), value.c_str());
  };
  for (const auto& [key, value] : options)
    set_default(key, value);
  // MUMPS reports a singular tangent only with its null-pivot detection on
  // (ICNTL(24) = 1; INFOG(28) then counts the null pivots), and with a
  // threshold CNTL(3) = 1e-12 relative to the matrix norm: its default
  // (eps 1e-5 ||A||) misses the free rigid mode of case 1's remainder
  // (measured: ||Ax - b||/||b|| = 6.2 and no null pivot found). Without
  // detection a free rigid mode gives a wrong solution and no error:
  // docs/numerics.md, "No equilibrium or solver failure".
  set_default("mat_mumps_icntl_24", "1");
  set_default("mat_mumps_cntl_3", fmt::format("{:g}", kNullPivotThreshold));
  _solver.set_options_prefix(prefix);
  // A bad option value (an unknown KSP or PC type, a factorisation package
  // PETSc does not have) is bad input: refused here, before any solve, in
  // PETSc's own words (without its error traceback on stderr).
  const std::string where = "PETSc options of the linear solver (the case's [solver.petsc], "
                            "or -" + prefix + "* on the command line): ";
  PetscPushErrorHandler(PetscIgnoreErrorHandler, nullptr);
  std::string error;
  try
  {
    _solver.set_from_options();
  }
  catch (const std::exception& e)
  {
    error = e.what();
  }
  PetscPopErrorHandler();
  if (!error.empty())
    throw InputError(where + error);
  PC pc;
  KSPGetPC(_solver.ksp(), &pc);
  MatSolverType package = nullptr;
  if (is_factorisation(pc) and PCFactorGetMatSolverType(pc, &package) == 0 and package)
  {
    PCType type;
    PCGetType(pc, &type);
    // (Packages register per matrix type: UMFPACK for sequential ones only.)
    int ranks = 1;
    MPI_Comm_size(comm, &ranks);
    PetscBool found = PETSC_FALSE;
    MatSolverTypeGet(package, ranks == 1 ? MATSEQAIJ : MATMPIAIJ,
                     std::string(type) == PCLU ? MAT_FACTOR_LU : MAT_FACTOR_CHOLESKY, nullptr,
                     &found, nullptr);
    if (!found)
      throw InputError(where + "pc_factor_mat_solver_type = " + std::string(package)
                       + ": this PETSc has no such " + std::string(type) + " factorisation on "
                       + std::to_string(ranks) + " rank(s) (mumps, superlu_dist; on one rank "
                       "also superlu, umfpack, cholmod, petsc)");
  }
}

std::string LinearSolver::description() const
{
  KSPType ksp_type;
  KSPGetType(_solver.ksp(), &ksp_type);
  PC pc;
  KSPGetPC(_solver.ksp(), &pc);
  PCType pc_type;
  PCGetType(pc, &pc_type);
  std::string s = std::string(ksp_type ? ksp_type : "?") + "/"
                  + (pc_type ? pc_type : "?");
  MatSolverType factor = nullptr;
  if (PCFactorGetMatSolverType(pc, &factor) == 0 and factor)
    s += "/" + std::string(factor);
  return s;
}

namespace
{
/// The factorisation's own word on singularity: a zero pivot (PETSc's
/// factor error, any direct solver), or MUMPS's null pivots (INFOG(28)
/// with ICNTL(24) = 1) or its "numerically singular" (INFOG(1) = -10).
/// Returns the reason in words, or "" if the factorisation did not say so.
std::string singular_factorisation(PC pc, PCFailedReason pc_reason)
{
  if (pc_reason == PC_FACTOR_STRUCT_ZEROPIVOT)
    return "structurally zero pivot";
  if (pc_reason == PC_FACTOR_NUMERIC_ZEROPIVOT)
    return "numerically zero pivot";
  MatSolverType type = nullptr;
  if (!is_factorisation(pc) or PCFactorGetMatSolverType(pc, &type) != 0 or !type
      or std::string(type) != MATSOLVERMUMPS)
    return "";
  Mat F;
  if (PCFactorGetMatrix(pc, &F) != 0)
    return "";
  PetscInt infog1 = 0, null_pivots = 0;
  MatMumpsGetInfog(F, 1, &infog1);
  MatMumpsGetInfog(F, 28, &null_pivots);
  if (infog1 == -10)
    return "MUMPS: numerically singular matrix (INFOG(1) = -10)";
  if (null_pivots > 0)
    return "MUMPS found " + std::to_string(null_pivots) + " null pivot(s) (INFOG(28))";
  return "";
}

/// Another direct factorisation package (UMFPACK, SuperLU, ...) that gave a
/// poor solution without saying why: factor A again with MUMPS and its
/// null-pivot detection, which says whether A is singular. Only then, on a
/// direct solve that already failed (costs one factorisation).
std::string probe_singularity(Mat A, Vec b)
{
  MPI_Comm comm = PetscObjectComm(reinterpret_cast<PetscObject>(A));
  KSP ksp;
  KSPCreate(comm, &ksp);
  KSPSetOperators(ksp, A, A);
  KSPSetType(ksp, KSPPREONLY);
  PC pc;
  KSPGetPC(ksp, &pc);
  PCSetType(pc, PCLU);
  PCFactorSetMatSolverType(pc, MATSOLVERMUMPS);
  PCFactorSetUpMatSolverType(pc);
  Mat F;
  PCFactorGetMatrix(pc, &F);
  MatMumpsSetIcntl(F, 24, 1);
  MatMumpsSetCntl(F, 3, kNullPivotThreshold);
  Vec x;
  VecDuplicate(b, &x);
  PetscPushErrorHandler(PetscIgnoreErrorHandler, nullptr);
  const PetscErrorCode ierr = KSPSolve(ksp, b, x);
  PetscPopErrorHandler();
  std::string singular;
  if (ierr == 0)
  {
    PCFailedReason reason = PC_NOERROR;
    PCGetFailedReason(pc, &reason);
    singular = singular_factorisation(pc, reason);
  }
  VecDestroy(&x);
  KSPDestroy(&ksp);
  return singular.empty() ? "" : "checked with MUMPS: " + singular;
}
} // namespace

void LinearSolver::solve(Mat A, Vec x, Vec b)
{
  if (A != _last_operator)
  {
    // A new matrix (new active set, new mesh): it may differ in size and
    // pattern, so the preconditioner starts afresh. (The KSP holds a
    // reference to the previous matrix, so a new one has a new address.)
    if (_last_operator)
      KSPReset(_solver.ksp());
    _solver.set_operator(A);
    _solver.set_from_options();
    _last_operator = A;
  }
  else
  {
    // Same matrix object, new values, same pattern: PETSc reuses the
    // symbolic factorisation.
    KSPSetOperators(_solver.ksp(), A, A);
  }
  dl::common::Timer t("hopper: linear solve");
  // A PETSc error inside the solve (e.g. a factorisation that runs out of
  // memory) is a failed solve like any other.
  std::string petsc_error;
  try
  {
    _solver.solve(x, b);
  }
  catch (const std::exception& e)
  {
    petsc_error = e.what();
  }
  KSPConvergedReason reason;
  KSPGetConvergedReason(_solver.ksp(), &reason);
  PC pc;
  KSPGetPC(_solver.ksp(), &pc);
  PCFailedReason pc_reason = PC_NOERROR;
  PCGetFailedReason(pc, &pc_reason);
  std::string singular = singular_factorisation(pc, pc_reason);

  // True residual: a direct solver with -ksp_type preonly never checks.
  double relative = NAN;
  if (petsc_error.empty())
  {
    Vec r;
    VecDuplicate(b, &r);
    MatMult(A, x, r);
    VecAXPY(r, -1.0, b);
    PetscReal rn, bn;
    VecNorm(r, NORM_2, &rn);
    VecNorm(b, NORM_2, &bn);
    VecDestroy(&r);
    relative = bn > 0 ? rn / bn : rn;
  }
  const bool accurate = relative <= kLinearResidualTolerance;
  if (petsc_error.empty() and reason >= 0 and accurate)
    return; // solved (a singular but consistent system is solved too)

  std::ostringstream s;
  s << "linear solver (" << description() << ") ";
  if (!petsc_error.empty())
    s << "raised a PETSc error: " << petsc_error;
  else if (reason < 0)
    s << "failed, KSP reason " << static_cast<int>(reason) << " ("
      << KSPConvergedReasons[reason] << ")";
  else
    s << "returned a poor solution: ||Ax - b|| / ||b|| = " << relative;
  if (pc_reason != PC_NOERROR)
    s << ", PC failed reason " << static_cast<int>(pc_reason) << " ("
      << PCFailedReasons[pc_reason] << ")";
  // A direct solve whose package does not report null pivots: ask MUMPS.
  KSPType ksp_type;
  KSPGetType(_solver.ksp(), &ksp_type);
  if (singular.empty() and petsc_error.empty() and !accurate and is_factorisation(pc)
      and std::string(ksp_type) == KSPPREONLY)
    singular = probe_singularity(A, b);
  // Singular only if the factorisation says so AND the residual shows that
  // the system has no solution: then the tangent has a null space.
  const bool confirmed = !singular.empty() and !accurate;
  if (!singular.empty())
    s << "; the factorisation reports a singular matrix: " << singular;
  // A failed preconditioner stays failed: PETSc then refuses every later
  // solve with the same reason, whatever the new values (measured: a
  // collapse trial whose factorisation failed made every retry fail in 0
  // Newton iterations). Reset, so that the next solve factorises anew.
  if (pc_reason != PC_NOERROR or !petsc_error.empty())
  {
    KSPReset(_solver.ksp());
    _last_operator = nullptr;
  }
  throw LinearSolveError(s.str(), static_cast<int>(reason), static_cast<int>(pc_reason),
                         confirmed, relative);
}

namespace
{
/// Relative size of a Newton correction below which u is at round-off.
constexpr double kStepTolerance = 1e-12;
/// ... accepted only if the residual is this small relative to ||F(0)||.
constexpr double kRoundoffResidual = 1e-6;

/// A Vec that wraps memory written behind PETSc's back must be told, or it
/// returns cached norms (VecRestoreArray bumps its state).
void mark_modified(Vec v)
{
  PetscScalar* a;
  VecGetArray(v, &a);
  VecRestoreArray(v, &a);
}

dl::la::petsc::Matrix create_jacobian_matrix(const dl::fem::Form<T>& J,
                                             const std::vector<std::int32_t>& diag)
{
  dl::la::SparsityPattern pattern = dl::fem::create_sparsity_pattern(J);
  // Dofs no integral reaches need a diagonal entry to be pinned.
  pattern.insert_diagonal(diag);
  pattern.assemble();
  return dl::la::petsc::Matrix(
      dl::la::petsc::create_matrix(J.mesh()->comm(), pattern, "aij"), false);
}
} // namespace

NonlinearProblem::NonlinearProblem(
    std::shared_ptr<const dl::fem::Form<T>> F,
    std::shared_ptr<const dl::fem::Form<T>> J,
    std::shared_ptr<dl::fem::Function<T>> u, BCs bcs,
    const std::vector<std::int32_t>& extra_diagonal)
    : _F(F), _J(J), _u(u), _bcs(std::move(bcs)),
      _b(u->x()->map(), u->x()->bs()), _du(u->x()->map(), u->x()->bs()),
      _u_trial(u->x()->map(), u->x()->bs()),
      _A(create_jacobian_matrix(*J, extra_diagonal))
{
  _b_petsc = dl::la::petsc::create_vector_wrap(_b);
  _du_petsc = dl::la::petsc::create_vector_wrap(_du);
}

NonlinearProblem::~NonlinearProblem()
{
  VecDestroy(&_b_petsc);
  VecDestroy(&_du_petsc);
}

const dl::la::Vector<T>& NonlinearProblem::raw_residual()
{
  bool state_failed = false;
  if (_state_update)
  {
    dl::common::Timer t("hopper: material point update");
    _u->x()->scatter_fwd();
    try
    {
      _state_update();
    }
    catch (const std::invalid_argument&)
    {
      state_failed = true; // on this rank: the NaN reaches all through the norm
    }
  }
  dl::common::Timer t("hopper: assemble residual");
  std::fill(_b.mutable_array().begin(), _b.mutable_array().end(), 0.0);
  dl::fem::assemble_vector<T>(_b.mutable_array(), *_F);
  _b.scatter_rev(std::plus<T>()); // collective: every rank gets here
  if (!_nodal_force.empty())
  {
    auto b = _b.mutable_array();
    const std::size_t owned = _b.map()->size_local() * _b.bs();
    for (std::size_t i = 0; i < owned; ++i)
      b[i] -= _nodal_force[i];
  }
  if (state_failed)
    std::fill(_b.mutable_array().begin(), _b.mutable_array().end(), NAN);
  // _b_petsc wraps this memory: PETSc must forget its cached norms.
  mark_modified(_b_petsc);
  return _b;
}

double NonlinearProblem::assemble_residual()
{
  raw_residual();
  // Constrained rows: F = u - g (zero once u satisfies the conditions).
  dl::fem::set_bc<T>(_b.mutable_array(), _bcs, _u->x()->array(), -1.0);
  mark_modified(_b_petsc);
  PetscReal norm;
  VecNorm(_b_petsc, NORM_2, &norm);
  return norm;
}

void NonlinearProblem::assemble_jacobian()
{
  dl::common::Timer t("hopper: assemble jacobian");
  Mat A = _A.mat();
  MatZeroEntries(A);
  dl::fem::assemble_matrix(dl::la::petsc::Matrix::set_block_fn(A, ADD_VALUES),
                           *_J, _bcs);
  MatAssemblyBegin(A, MAT_FLUSH_ASSEMBLY);
  MatAssemblyEnd(A, MAT_FLUSH_ASSEMBLY);
  dl::fem::set_diagonal<T>(dl::la::petsc::Matrix::set_fn(A, INSERT_VALUES),
                           *_J->function_spaces()[0], _bcs);
  MatAssemblyBegin(A, MAT_FINAL_ASSEMBLY);
  MatAssemblyEnd(A, MAT_FINAL_ASSEMBLY);
}

LineSearchStep directional_line_search(
    double g0, const std::function<std::pair<double, double>(double)>& trial,
    int max_evaluations)
{
  // The slope is sought to half its start, |g(alpha)| <= g0 / 2 (a loose
  // test: the next Newton step does the rest), with alpha <= 16.
  constexpr double eta = 0.5, max_alpha = 16.0;
  if (!(g0 > 0))
    return {NAN, NAN};
  double a_lo = 0, g_lo = g0, a_hi = INFINITY, g_hi = NAN;
  double alpha = 1.0, best_alpha = NAN, best_g = INFINITY, norm = NAN, best_norm = NAN;
  for (int k = 0; k <= max_evaluations; ++k)
  {
    double g;
    std::tie(norm, g) = trial(alpha);
    if (!std::isfinite(norm) or !std::isfinite(g))
    {
      a_hi = alpha; // too far (a state that cannot be evaluated): back off
      g_hi = NAN;
      alpha = 0.5 * (a_lo + alpha);
      continue;
    }
    if (std::abs(g) < best_g)
    {
      best_g = std::abs(g);
      best_alpha = alpha;
      best_norm = norm;
    }
    if (std::abs(g) <= eta * g0)
      return {alpha, norm};
    if (g > 0)
      std::tie(a_lo, g_lo) = std::pair{alpha, g};
    else
      std::tie(a_hi, g_hi) = std::pair{alpha, g};
    if (std::isinf(a_hi)) // still descending: secant extrapolation, at least doubling
      alpha = std::min(max_alpha, std::max(2 * a_lo, a_lo * g0 / (g0 - g_lo)));
    else if (std::isfinite(g_hi)) // bracketed: regula falsi
      alpha = a_lo + (a_hi - a_lo) * g_lo / (g_lo - g_hi);
    else
      alpha = 0.5 * (a_lo + a_hi);
    if (a_lo >= max_alpha)
      break;
  }
  if (!std::isfinite(best_alpha))
    return {NAN, NAN};
  if (best_alpha != alpha or norm != best_norm)
    best_norm = trial(best_alpha).first;
  return {best_alpha, best_norm};
}

NewtonReport NonlinearProblem::solve(LinearSolver& solver,
                                     const NewtonSettings& settings)
{
  NewtonReport report;
  auto& u = *_u->x();

  // The load scale: ||L||, or ||F(0)||, the residual of the zero field
  // (forces only), on the free dofs.
  if (_load)
  {
    std::fill(_b.mutable_array().begin(), _b.mutable_array().end(), 0.0);
    dl::fem::assemble_vector<T>(_b.mutable_array(), *_load);
    _b.scatter_rev(std::plus<T>());
  }
  else
  {
    std::copy(u.array().begin(), u.array().end(), _u_trial.mutable_array().begin());
    std::fill(u.mutable_array().begin(), u.mutable_array().end(), 0.0);
    raw_residual();
    std::copy(_u_trial.array().begin(), _u_trial.array().end(), u.mutable_array().begin());
  }
  dl::fem::set_bc<T>(_b.mutable_array(), _bcs, 0.0); // forces only
  mark_modified(_b_petsc);
  VecNorm(_b_petsc, NORM_2, &report.reference_norm);

  // Newton increments are then homogeneous at constrained dofs.
  dl::fem::set_bc<T>(u.mutable_array(), _bcs);
  u.scatter_fwd();
  double norm = assemble_residual();
  report.residuals.push_back(norm);

  // Without body force the load is the prescribed displacement: the first
  // residual measures it.
  report.reference_norm = std::max(report.reference_norm, norm);
  if (report.reference_norm == 0.0)
    report.reference_norm = 1.0;
  const double tol = settings.rtol * report.reference_norm;
  while (true)
  {
    if (!std::isfinite(norm))
    {
      report.message = "residual is not finite (NaN or Inf)";
      report.non_finite = true;
      return report;
    }
    if (norm <= tol)
    {
      report.converged = true;
      return report;
    }
    if (report.iterations >= settings.max_iterations)
    {
      report.iteration_limit = true;
      report.message = "no convergence in "
                       + std::to_string(settings.max_iterations)
                       + " Newton iterations";
      return report;
    }
    assemble_jacobian();
    try
    {
      try
      {
        solver.solve(_A.mat(), _du_petsc, _b_petsc);
      }
      catch (const LinearSolveError& e)
      {
        // (a poor solution of a solve that ran: ill-conditioned, or singular)
        if (!_tangent_fallback or !std::isfinite(e.relative_residual))
          throw;
        _tangent_fallback();
        assemble_jacobian();
        solver.solve(_A.mat(), _du_petsc, _b_petsc);
        ++report.regularised_iterations;
      }
    }
    catch (const LinearSolveError& e)
    {
      report.message = e.what();
      report.singular = e.singular_factorisation;
      report.linear_solver_failed = !e.singular_factorisation;
      report.poor_solution = std::isfinite(e.relative_residual);
      return report;
    }
    ++report.iterations;
    _du.scatter_fwd();

    // Converged to round-off: the full Newton correction no longer changes
    // u. With a stiff wall (gamma0 >~ 1e5) the residual has a floor of
    // ~eps gamma |u| above rtol ||F(0)||, and would stall there for ever.
    // (Only near convergence: a stuck iteration far from it is a failure.)
    const double du_norm = dl::la::norm(_du), u_norm = dl::la::norm(u);
    if (du_norm <= kStepTolerance * u_norm and norm <= kRoundoffResidual * report.reference_norm)
    {
      report.converged = true;
      report.message = "converged to round-off (Newton correction "
                       + std::to_string(du_norm / u_norm) + " of |u|; residual "
                       + std::to_string(norm / report.reference_norm) + " of ||F(0)||)";
      return report;
    }


    std::copy(u.array().begin(), u.array().end(),
              _u_trial.mutable_array().begin());
    if (settings.line_search == LineSearch::directional)
    {
      // g(alpha) = du . F(u0 - alpha du); _b holds F(u0), just solved for.
      auto slope = [&]
      {
        double g = 0;
        VecDot(_du_petsc, _b_petsc, &g);
        return g;
      };
      auto u0 = _u_trial.array();
      auto du = _du.array();
      auto trial = [&](double alpha)
      {
        auto ua = u.mutable_array();
        for (std::size_t i = 0; i < ua.size(); ++i)
          ua[i] = u0[i] - alpha * du[i];
        const double r = assemble_residual();
        return std::pair{r, std::isfinite(r) ? slope() : NAN};
      };
      const LineSearchStep step
          = directional_line_search(slope(), trial, settings.max_backtracks);
      if (std::isfinite(step.alpha))
      {
        norm = step.norm;
        report.residuals.push_back(norm);
        continue;
      }
      // Not a descent direction: backtracking on ||F|| instead.
    }

    // Backtracking: accept the first step that lowers ||F||, else the best.
    double alpha = 1.0, best_alpha = 1.0, best_norm = INFINITY;
    for (int k = 0; k <= settings.max_backtracks; ++k, alpha *= 0.5)
    {
      auto ua = u.mutable_array();
      auto u0 = _u_trial.array();
      auto du = _du.array();
      for (std::size_t i = 0; i < ua.size(); ++i)
        ua[i] = u0[i] - alpha * du[i];
      const double trial = assemble_residual();
      if (trial < best_norm)
      {
        best_norm = trial;
        best_alpha = alpha;
      }
      if (trial < (1.0 - 1e-4 * alpha) * norm)
        break;
    }
    if (best_alpha != alpha or !(best_norm < (1.0 - 1e-4 * alpha) * norm))
    {
      // No step decreased enough: take the best one tried.
      auto ua = u.mutable_array();
      auto u0 = _u_trial.array();
      auto du = _du.array();
      for (std::size_t i = 0; i < ua.size(); ++i)
        ua[i] = u0[i] - best_alpha * du[i];
      best_norm = assemble_residual();
    }
    norm = best_norm;
    report.residuals.push_back(norm);
  }
}

} // namespace hopper
