#include "plasticity/limit_analysis.h"

#include <dolfinx/fem/DirichletBC.h>
#include <dolfinx/mesh/generation.h>
#include <dolfinx/mesh/utils.h>

#include <chrono>
#include <cstdlib>
#include <cmath>
#include <iostream>
#include <sstream>

namespace hopper::plasticity
{
namespace dm = dolfinx::mesh;
namespace df = dolfinx::fem;

namespace
{
using Marker = std::function<bool(double, double)>;

/// Integer grid (i, j) of create_rectangle([0, nx] x [0, ny]) mapped by f.
std::shared_ptr<dm::Mesh> mapped_grid(MPI_Comm comm, int nx, int ny,
                                      const std::function<std::array<double, 2>(int, int)>& f)
{
  auto mesh = std::make_shared<dm::Mesh>(dm::create_rectangle(
      comm, {{{0.0, 0.0}, {double(nx), double(ny)}}},
      {std::size_t(nx), std::size_t(ny)}, dm::CellType::triangle, dm::GhostMode::none,
      dm::DiagonalType::right));
  auto x = mesh->geometry().x();
  for (std::size_t k = 0; k < x.size() / 3; ++k)
  {
    const int i = static_cast<int>(std::lround(x[3 * k]));
    const int j = static_cast<int>(std::lround(x[3 * k + 1]));
    const auto p = f(i, j);
    x[3 * k] = p[0];
    x[3 * k + 1] = p[1];
  }
  mesh->topology_mutable().create_entities(1);
  mesh->topology_mutable().create_connectivity(1, 2);
  return mesh;
}

std::vector<std::int32_t> boundary_facets(const dm::Mesh& mesh, const Marker& on)
{
  return dm::locate_entities_boundary(
      mesh, 1,
      [&](auto&& x) -> xt::xtensor<bool, 1>
      {
        xt::xtensor<bool, 1> m = xt::zeros<bool>({x.shape(1)});
        for (std::size_t i = 0; i < x.shape(1); ++i)
          m(i) = on(x(0, i), x(1, i));
        return m;
      });
}

/// u_c = value (component c, or both when c < 0) on the facets where `on`.
std::shared_ptr<const df::DirichletBC<T>>
fix(const PlasticProblem& P, int c, const Marker& on,
    std::shared_ptr<const df::Constant<T>> value = nullptr,
    std::vector<std::int32_t>* dofs_out = nullptr)
{
  auto V = P.V();
  const auto facets = boundary_facets(*V->mesh(), on);
  if (c < 0)
  {
    auto dofs = df::locate_dofs_topological(*V, 1, facets);
    return std::make_shared<const df::DirichletBC<T>>(std::vector<T>{0.0, 0.0}, dofs, V);
  }
  auto Vc = V->sub({c});
  auto dofs = df::locate_dofs_topological(*Vc, 1, facets);
  if (dofs_out)
    *dofs_out = dofs;
  if (!value)
    value = std::make_shared<const df::Constant<T>>(0.0);
  return std::make_shared<const df::DirichletBC<T>>(value, dofs, Vc);
}

LinearSolver make_solver(MPI_Comm comm)
{
  // LU with MUMPS: the tangent is non-symmetric when psi != phi.
  return LinearSolver(comm, "plastic_",
                      {{"ksp_type", "preonly"}, {"pc_type", "lu"},
                       {"pc_factor_mat_solver_type", "mumps"}});
}

double seconds_since(std::chrono::steady_clock::time_point t0)
{
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

} // namespace

std::shared_ptr<dm::Mesh> footing_mesh(MPI_Comm comm, double b, double L, double D, int nx,
                                       int nx1, int ny, double p)
{
  return mapped_grid(comm, nx, ny,
                     [=](int i, int j) -> std::array<double, 2>
                     {
                       double x;
                       if (i <= nx1)
                         x = b * (1 - std::pow(1 - double(i) / nx1, p));
                       else
                         x = b + (L - b) * std::pow(double(i - nx1) / (nx - nx1), p);
                       const double s = 1.0 - double(j) / ny; // 1 at the bottom
                       return {x, -D * std::pow(s, p)};
                     });
}

std::shared_ptr<dm::Mesh> cut_mesh(MPI_Comm comm, double L, double H, int nx, int ny,
                                   double p)
{
  return mapped_grid(comm, nx, ny,
                     [=](int i, int j) -> std::array<double, 2>
                     { return {L * std::pow(double(i) / nx, p), H * double(j) / ny}; });
}

std::shared_ptr<dm::Mesh> slope_mesh(MPI_Comm comm, double H, double crest, double s, int nx,
                                     int ny)
{
  return mapped_grid(comm, nx, ny,
                     [=](int i, int j) -> std::array<double, 2>
                     {
                       const double y = H * double(j) / ny;
                       const double width = crest + s * (H - y);
                       return {width * double(i) / nx, y};
                     });
}

CollapseResult find_collapse(IncrementalProblem& P, LinearSolver& solver,
                             const std::function<void(double)>& apply, double start,
                             double step, const StepSettings& settings,
                             const CollapseCriterion& crit, double waypoint,
                             const std::function<void(double)>& on_commit)
{
  const auto t0 = std::chrono::steady_clock::now();
  CollapseResult R;
  StepSettings s = settings;
  s.max_iterations = crit.max_iterations;
  double lo = start, hi = INFINITY, dp = step;
  enum Outcome { converged, beyond, unclassified };
  bool last_solver_error = false; // the last attempt: NaN or a failed linear solve
  double last_failed = NAN;       // the parameter of the last attempt that did not converge
  std::vector<std::pair<double, double>> path; // (p, compliance ratio) of converged steps
  auto attempt = [&](double p) -> Outcome
  {
    const double u_ref = P.max_displacement();
    apply(p);
    const StepReport rep = P.solve(solver, s);
    ++R.steps;
    // Incremental compliance relative to the secant one of the history:
    // (max|du| / max|u_n|) / (dp / p_n); ~1 for an elastic response,
    // unbounded along a mechanism.
    const double runaway = (rep.max_increment / std::max(u_ref, 1e-300))
                           / (std::abs(p - lo) / std::max(std::abs(lo), 1e-300));
    Outcome o;
    if (rep.converged)
      o = converged;
    else if (!rep.non_finite and (!rep.linear_solver_failed or rep.ill_conditioned)
             and rep.plastic_fraction >= crit.min_plastic_fraction
             and runaway >= crit.runaway_factor)
      o = beyond;
    else
      o = unclassified;
    last_solver_error = rep.non_finite or (rep.linear_solver_failed and !rep.ill_conditioned);
    if (o != converged)
      last_failed = p;
    std::ostringstream line;
    line << "p = " << p << ": "
         << (o == converged ? "converged" : o == beyond ? "NO EQUILIBRIUM" : "solver failure")
         << " in " << rep.iterations << " it, plastic " << rep.plastic_fraction
         << ", compliance ratio " << runaway << ", |R| " << rep.residuals.back()
         << (rep.message.empty() ? "" : " (" + rep.message.substr(0, 80) + ")");
    R.log.push_back(line.str());
    if (settings.verbose)
      std::cout << "  " << line.str() << "\n";
    if (o == converged)
    {
      P.commit();
      if (on_commit)
        on_commit(p);
      path.emplace_back(p, runaway);
      ++R.converged_steps;
      R.newton_iterations += rep.iterations;
      R.max_newton_converged = std::max(R.max_newton_converged, rep.iterations);
    }
    else
      P.rollback();
    return o;
  };
  // A failure that is not a mechanism: retried from the state at lo in two
  // half increments (recursively, crit.substep_depth levels); a converged
  // half step moves lo up.
  std::function<Outcome(double, int)> trial = [&](double p, int depth) -> Outcome
  {
    const Outcome o = attempt(p);
    if (o != unclassified or depth >= crit.substep_depth)
      return o;
    const double mid = 0.5 * (lo + p);
    const Outcome o1 = trial(mid, depth + 1);
    if (o1 != converged)
      return o1;
    lo = mid;
    return trial(p, depth + 1);
  };
  // The bracket's upper end and how it was judged: the outcome of its last
  // attempt, and the lo that attempt started from (a trial that substeps
  // moves lo first, so its last attempt is always from the lo it returns).
  // The end is where that attempt was made: a trial of p whose half step
  // fails is judged at the half step.
  Outcome hi_outcome = unclassified;
  bool hi_solver_error = false;
  double hi_from = NAN;
  auto set_hi = [&](Outcome o)
  {
    hi = last_failed;
    hi_outcome = o;
    hi_solver_error = last_solver_error;
    hi_from = lo;
  };
  // Increase until collapse, then bisect; every trial from the state at lo.
  while (!(hi - lo <= crit.relative_bracket * lo))
  {
    double target = std::isinf(hi) ? lo + dp : 0.5 * (lo + hi);
    if (std::isinf(hi) and lo < waypoint and target > waypoint)
      target = waypoint;
    const Outcome o = trial(target, 0);
    if (o == converged)
      lo = target;
    else if (o == beyond)
      set_hi(o);
    else if (std::isinf(hi) and dp > crit.relative_bracket * lo)
      dp *= 0.5; // a solver failure before any collapse: smaller increments
    else
    {
      ++R.unclassified; // conservative: treated as beyond, but counted
      set_hi(o);
    }
    if (R.steps > 200)
      throw std::runtime_error("find_collapse: no bracket after 200 steps");
  }
  // Confirmation: hi was possibly judged from a lo far below; try it again
  // from the final lo (a small increment, the easiest step for Newton). If
  // it converges, the bracket was at a premature Newton failure: continue
  // upwards from there.
  // Where hi's last attempt already started from the final lo (the last
  // bisection step failed), the re-test would repeat that attempt from the
  // same committed state, outcome for outcome: skip it.
  for (int round = 0; round < crit.confirmations and hi_from != lo; ++round)
  {
    const double gap = hi - lo;
    const Outcome o = trial(hi, 0);
    if (o != converged)
    {
      if (o == unclassified)
        ++R.unclassified;
      set_hi(o);
      break;
    }
    ++R.false_brackets;
    lo = hi;
    hi = INFINITY;
    dp = std::max(gap, 2 * crit.relative_bracket * lo);
    while (!(hi - lo <= crit.relative_bracket * lo))
    {
      double target = std::isinf(hi) ? lo + dp : 0.5 * (lo + hi);
      if (std::isinf(hi) and lo < waypoint and target > waypoint)
        target = waypoint;
      const Outcome o2 = trial(target, 0);
      if (o2 == converged)
        lo = target;
      else
      {
        if (o2 == unclassified)
          ++R.unclassified;
        set_hi(o2);
      }
      if (R.steps > 300)
        throw std::runtime_error("find_collapse: no bracket after 300 steps");
    }
  }
  // Confirmed: hi's last attempt started from the final lo (the re-test,
  // or a bisection step after the last move of lo) and was beyond
  // collapse; or it failed otherwise, not by a solver error, and the
  // converged branch just below lo had lost its stiffness.
  if (hi_from == lo)
  {
    R.confirmed = hi_outcome == beyond;
    if (hi_outcome == unclassified and !hi_solver_error)
      for (const auto& [p, ratio] : path)
        if (p >= (1 - crit.path_window) * lo and p <= lo and ratio >= crit.runaway_factor)
          R.confirmed = R.confirmed_by_path = true;
  }
  for (const auto& [p, ratio] : path)
    if (ratio > R.path_compliance)
    {
      R.path_compliance = ratio;
      R.path_compliance_at = p;
    }
  R.lo = lo;
  R.hi = hi;
  R.seconds = seconds_since(t0);
  return R;
}

FootingResult prandtl_footing(int degree, int level, bool verbose)
{
  const auto t0 = std::chrono::steady_clock::now();
  MPI_Comm comm = MPI_COMM_WORLD;
  const double b = 1, L = 5, D = 3, c = 1;
  const int nx = 16 * level, nx1 = 6 * level, ny = 8 * level;
  auto mesh = footing_mesh(comm, b, L, D, nx, nx1, ny, 1.6);
  PlasticProblem P(mesh, degree, Elastic{1000 * c, 0.3}, MohrCoulomb{c, 0.0, 0.0, {}});
  const double eps = 1e-9;
  auto delta = std::make_shared<df::Constant<T>>(0.0);
  std::vector<std::int32_t> footing_dofs;
  P.set_bcs({fix(P, -1, [&](double, double y) { return std::abs(y + D) < eps; }),
             fix(P, 0, [&](double x, double) { return std::abs(x) < eps or std::abs(x - L) < eps; }),
             fix(P, 1, [&](double x, double y) { return std::abs(y) < eps and x <= b + eps; },
                 delta, &footing_dofs)});
  LinearSolver solver = make_solver(comm);
  StepSettings s;
  s.verbose = verbose;
  FootingResult R;
  R.cells = mesh->topology().index_map(2)->size_global();
  R.dofs = P.V()->dofmap()->index_map->size_global() * 2;
  const int steps = 25;
  const double dmax = 0.05 * b;
  for (int k = 1; k <= steps; ++k)
  {
    delta->value[0] = -dmax * k / steps;
    const StepReport rep = P.solve(solver, s);
    if (!rep.converged)
      throw std::runtime_error("prandtl_footing: step " + std::to_string(k)
                               + " did not converge: " + rep.message);
    P.commit();
    ++R.steps;
    R.newton_iterations += rep.iterations;
    R.max_newton = std::max(R.max_newton, rep.iterations);
    R.residual_history = rep.residuals;
    const double q = -P.reaction(footing_dofs) / b;
    R.curve.emplace_back(dmax * k / steps / b, q / c);
    if (k == (4 * steps) / 5)
      R.q_over_c_before = q / c;
    R.q_over_c = q / c;
  }
  R.seconds = seconds_since(t0);
  return R;
}

CollapseResult vertical_cut(int degree, int level, bool verbose)
{
  MPI_Comm comm = MPI_COMM_WORLD;
  const double H = 1, L = 2 * H, c = 1;
  auto mesh = cut_mesh(comm, L, H, 16 * level, 8 * level, 1.5);
  PlasticProblem P(mesh, degree, Elastic{1000 * c, 0.3}, MohrCoulomb{c, 0.0, 0.0, {}});
  const double eps = 1e-9;
  P.set_bcs({fix(P, -1, [&](double, double y) { return std::abs(y) < eps; }),
             fix(P, 0, [&](double x, double) { return std::abs(x - L) < eps; })});
  LinearSolver solver = make_solver(comm);
  StepSettings s;
  s.verbose = verbose;
  // Parameter: the stability number N = gamma H / c.
  CollapseResult R = find_collapse(
      P, solver, [&](double N) { P.set_unit_weight(N * c / H); }, 0.0, 2.0, s,
      CollapseCriterion{});
  return R;
}

CollapseResult slope_factor_of_safety(int degree, int level, bool verbose, bool associated,
                                      double apex_rounding)
{
  MPI_Comm comm = MPI_COMM_WORLD;
  const double H = 1, gamma = 1, c = 0.05 * gamma * H, phi = 20.0 * M_PI / 180.0;
  const double crest = 1.5 * H, slope = 2.0;
  auto mesh = slope_mesh(comm, H, crest, slope, 14 * level, 4 * level);
  const Elastic el{500 * gamma * H, 0.3};
  auto reduced = [&](double F)
  {
    const double phi_F = std::atan(std::tan(phi) / F);
    return MohrCoulomb{c / F, phi_F, associated ? phi_F : 0.0, {}, apex_rounding};
  };
  PlasticProblem P(mesh, degree, el, reduced(1.0));
  const double eps = 1e-9;
  P.set_bcs({fix(P, -1, [&](double, double y) { return std::abs(y) < eps; }),
             fix(P, 0, [&](double x, double) { return std::abs(x) < eps; })});
  LinearSolver solver = make_solver(comm);
  StepSettings s;
  s.verbose = verbose;
  // The directional line search follows the energy's slope, which exists
  // for associated flow only (measured with psi = 0: F 1.364 / 1.328 at
  // levels 2 / 3 against 1.394 / 1.351 by residual backtracking,
  // bench/results/plasticity_benchmarks.md).
  s.line_search = line_search_for(associated);
  // Gravity on at F = 1 (four steps), then strength reduction from there.
  StepSettings sg = s;
  sg.max_iterations = 60;
  // Adaptive: a step that does not converge is halved (down to 1/256).
  double f = 0, df_ = 0.25;
  while (f < 1.0)
  {
    const double target = std::min(1.0, f + df_);
    P.set_unit_weight(target * gamma);
    const StepReport rep = P.solve(solver, sg);
    if (verbose)
      std::cout << "  gravity " << target << ": " << (rep.converged ? "converged" : "failed")
                << " in " << rep.iterations << " it, |R| " << rep.residuals.back() << "\n";
    if (rep.converged)
    {
      P.commit();
      f = target;
    }
    else
    {
      P.rollback();
      df_ *= 0.5;
      if (df_ < 1.0 / 256)
        throw std::runtime_error("slope: gravity step did not converge: " + rep.message);
    }
  }
  CollapseCriterion crit;
  return find_collapse(
      P, solver, [&](double F) { P.set_material(reduced(F)); }, 1.0, 0.2, s, crit);
}

StrengthReductionResult slope_static_limit(
    int degree, int level, bool verbose,
    const std::function<void(StaticLimit&, const StrengthReductionResult&)>& then)
{
  MPI_Comm comm = MPI_COMM_WORLD;
  const double H = 1, gamma = 1, c = 0.05 * gamma * H, phi = 20.0 * M_PI / 180.0;
  auto mesh = slope_mesh(comm, H, 1.5 * H, 2.0, 14 * level, 4 * level);
  PlasticProblem P(mesh, degree, Elastic{500 * gamma * H, 0.3}, MohrCoulomb{c, phi, phi, {}, 0});
  const double eps = 1e-9;
  P.set_bcs({fix(P, -1, [&](double, double y) { return std::abs(y) < eps; }),
             fix(P, 0, [&](double x, double) { return std::abs(x) < eps; })});
  const auto cells = mesh->topology().index_map(2);
  const std::size_t n = cells->size_local() + cells->num_ghosts();
  LinearSolver solver(comm, "limit_", static_limit_solver_options());
  StaticLimit limit(plasticity_body(P, gamma), std::vector<double>(n, c),
                    std::vector<double>(n, phi), gamma * H, solver);
  ConeProgramSettings settings;
  settings.verbose = verbose;
  const StrengthReductionResult r = limit.factor_of_safety(1e-4, settings);
  if (then)
    then(limit, r);
  return r;
}

} // namespace hopper::plasticity
