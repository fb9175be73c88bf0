#include "collapse.h"
#include "mpi_reductions.h"
#include "plasticity/static_limit.h"

#include "cascade.h"
#include "filling.h"
#include "tags.h"

#include <dolfinx/common/Timer.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace hopper
{
namespace
{
/// Whether any of the local `cells` (of any rank) has a facet tagged `tag`.
bool touches_boundary(const HopperModel& model, std::span<const std::int32_t> cells, int tag)
{
  const auto& topology = model.mesh()->topology();
  auto tags = model.boundary();
  std::vector<char> tagged(topology.index_map(1)->size_local() + topology.index_map(1)->num_ghosts(), 0);
  for (std::size_t i = 0; i < tags->indices().size(); ++i)
    if (tags->values()[i] == tag)
      tagged[tags->indices()[i]] = 1;
  auto c_to_f = topology.connectivity(2, 1);
  int any = 0;
  for (std::int32_t c : cells)
    for (std::int32_t f : c_to_f->links(c))
      any = any or tagged[f];
  MPI_Allreduce(MPI_IN_PLACE, &any, 1, MPI_INT, MPI_LOR, model.mesh()->comm());
  return any != 0;
}

/// The hopper as a body loaded in increments: a strength factor is the
/// load parameter; the committed state is the displacement and the
/// material points' state.
class HopperIncrement : public plasticity::IncrementalProblem
{
public:
  explicit HopperIncrement(HopperModel& model) : _model(model)
  {
    auto u = _model.displacement()->x()->array();
    _u_n.assign(u.begin(), u.end());
    _u_filled = _u_n;
  }

  void set_strength_factor(double F) { _model.set_plastic_parameters(false, F); }
  /// Solve each step from its elastic predictor (the gate release).
  bool from_predictor = false;
  /// u - u_n of the last step that did not converge.
  std::vector<double> failed_increment;

  plasticity::StepReport solve(LinearSolver& solver,
                               const plasticity::StepSettings& s) override
  {
    NewtonSettings ns{s.rtol, s.max_iterations, s.max_backtracks};
    ns.fallbacks = false; // not converging is the answer looked for
    ns.line_search = s.line_search;
    NewtonReport r = newton(solver, ns);
    // A stalled step (the iteration limit, no solver error) is tried once
    // more from the committed state with the other line search: near the
    // limit each stalls at states where the other does not (measured on
    // case 1, docs/numerics.md), and a step counts as beyond collapse only
    // if both fail. The report kept is the one whose iterate went further
    // (the clearer mechanism).
    if (retry_stalled_steps and !r.converged and r.iteration_limit)
    {
      const double first_increment = increment_norm();
      std::vector<double> first_u(_model.displacement()->x()->array().begin(),
                                  _model.displacement()->x()->array().end());
      rollback();
      NewtonSettings other = ns;
      other.line_search = ns.line_search == LineSearch::directional ? LineSearch::residual
                                                                     : LineSearch::directional;
      NewtonReport r2 = newton(solver, other);
      r2.iterations += r.iterations;
      if (r2.converged or increment_norm() >= first_increment)
        r = r2;
      else
      {
        auto u = _model.displacement()->x()->mutable_array();
        std::copy(first_u.begin(), first_u.end(), u.begin());
        _model.refresh_state();
        r.iterations = r2.iterations; // both attempts' solves
      }
    }
    plasticity::StepReport rep;
    rep.converged = r.converged;
    rep.iterations = r.iterations;
    rep.residuals = r.residuals;
    rep.reference = r.reference_norm;
    rep.message = r.message;
    rep.non_finite = r.non_finite;
    rep.singular = r.singular;
    rep.linear_solver_failed = r.linear_solver_failed;
    rep.ill_conditioned = r.poor_solution; // a PETSc error is never a mechanism
    rep.blended_iterations = r.regularised_iterations;
    rep.plastic_fraction = _model.plastic_fractions()[0];
    rep.max_increment = increment_norm();
    if (!r.converged) // the mechanism, if this was beyond collapse
    {
      auto u = _model.displacement()->x()->array();
      failed_increment.resize(u.size());
      for (std::size_t i = 0; i < u.size(); ++i)
        failed_increment[i] = u[i] - _u_n[i];
    }
    return rep;
  }
  /// Retry a stalled step with the other line search (CollapseSettings).
  bool retry_stalled_steps = true;

  void commit() override
  {
    _model.commit_state();
    auto u = _model.displacement()->x()->array();
    _u_n.assign(u.begin(), u.end());
  }

  void rollback() override
  {
    auto u = _model.displacement()->x()->mutable_array();
    std::copy(_u_n.begin(), _u_n.end(), u.begin());
    _model.refresh_state(); // the points' current state is the committed one again
  }

  /// The collapse criterion's secant reference: the displacement since the
  /// gate went (u_n - u_filled). The filling's own settlement (largest at
  /// the top of a tall bin) says nothing about a mechanism over the outlet
  /// and would hide a local one.
  double max_displacement() const override
  {
    double m = 0;
    for (std::size_t i = 0; i < _u_n.size(); ++i)
      m = std::max(m, std::abs(_u_n[i] - _u_filled[i]));
    return max_over_ranks(_model.mesh()->comm(), m);
  }
  /// Back to the filled displacement (the material points are restored
  /// by the caller); the filled state becomes the committed one.
  void reset_to_filled()
  {
    auto u = _model.displacement()->x()->mutable_array();
    std::copy(_u_filled.begin(), _u_filled.end(), u.begin());
    _model.refresh_state();
    commit();
  }
  /// max |u_n|, filling included (the gate release's reference).
  double max_total_displacement() const
  {
    double m = 0;
    for (double v : _u_n)
      m = std::max(m, std::abs(v));
    return max_over_ranks(_model.mesh()->comm(), m);
  }

private:
  NewtonReport newton(LinearSolver& solver, const NewtonSettings& ns)
  {
    return from_predictor ? _model.solve_from_elastic_predictor(solver, ns)
                          : _model.solve(solver, ns);
  }
  /// max |u - u_n| over the ranks.
  double increment_norm() const
  {
    double m = 0;
    auto u = _model.displacement()->x()->array();
    for (std::size_t i = 0; i < u.size(); ++i)
      m = std::max(m, std::abs(u[i] - _u_n[i]));
    return max_over_ranks(_model.mesh()->comm(), m);
  }

  HopperModel& _model;
  std::vector<double> _u_n, _u_filled;
};
} // namespace

StaticLimitCheck static_limit_check(const HopperModel& model, bool verbose, bool bracket)
{
  StaticLimitCheck r;
  if (model.tension_cutoff() < 1)
  {
    r.note = "not computed: the tension cut-off lies below the apex ([material] "
             "tension_cutoff < 1), and the cone program's cone has it at the apex only";
    return r;
  }
  const auto t0 = std::chrono::steady_clock::now();
  try
  {
    auto mesh = model.mesh();
    auto cells = mesh->topology().index_map(2);
    const std::size_t n = cells->size_local() + cells->num_ghosts();
    std::vector<double> cohesion(n, 0.0), phi(n, model.friction_angle());
    auto c = model.material().cohesion()->x()->array();
    auto dofmap = model.material().cohesion()->function_space()->dofmap();
    for (std::int32_t cell : model.active_cells())
      cohesion[cell] = c[dofmap->cell_dofs(cell)[0]];
    LinearSolver solver(mesh->comm(), "hopper_limit_", plasticity::static_limit_solver_options());
    plasticity::ConeProgramSettings cp;
    cp.verbose = verbose;
    auto count = [&](const plasticity::StrengthReductionResult& F)
    {
      r.programs += F.programs;
      r.iterations += F.iterations;
      return F.converged;
    };
    auto copy = [](const dolfinx::fem::Function<T>& f)
    {
      auto c = std::make_shared<dolfinx::fem::Function<T>>(f.function_space());
      std::copy(f.x()->array().begin(), f.x()->array().end(), c->x()->mutable_array().begin());
      return c;
    };
    plasticity::StaticLimit limit(model.limit_body(true), cohesion, phi, 0.0, solver);
    const plasticity::StrengthReductionResult hi = limit.factor_of_safety(1e-4, cp, 1.0);
    if (!count(hi))
      throw std::runtime_error("the secant for lambda(F) = 1 did not converge");
    r.F = hi.F;
    r.mechanism = copy(*limit.mechanism());
    r.non_dilating_wall = model.coulomb_walls() and !model.associated_wall_slip();
    if (r.non_dilating_wall)
    {
      // The non-dilating wall itself, by the fixed point on its normal
      // traction from the associated wall's; then the wall's adhesion
      // alone, the bracket's lower end, from there.
      plasticity::StrengthReductionResult nd;
      try
      {
        nd = limit.factor_of_safety_non_dilating_wall(cp, r.F);
      }
      catch (const std::exception& e)
      {
        // A failed program ends the fixed point only: the bracket decides.
        r.note = std::string("the non-dilating wall's fixed point: ") + e.what();
      }
      r.wall_steps = nd.wall_steps;
      r.wall_history = nd.wall_history;
      if (count(nd))
      {
        // The associated wall's F bounds the non-dilating wall's from above;
        // the fixed point can end above it by its own tolerance.
        r.F_wall = std::min(nd.F, r.F);
        r.mechanism = copy(*limit.mechanism());
      }
      if (bracket or !r.wall_immaterial())
      {
        plasticity::StaticLimit adhesion(model.limit_body(false), cohesion, phi, 0.0, solver);
        const plasticity::StrengthReductionResult lo = adhesion.factor_of_safety(
            1e-4, cp, std::isfinite(r.F_wall) ? r.F_wall : r.F);
        if (!count(lo))
          throw std::runtime_error("the secant for lambda(F) = 1 did not converge");
        r.F_lower = lo.F;
      }
    }
    r.computed = true;
  }
  catch (const std::exception& e)
  {
    r.note = std::string("not computed: ") + e.what();
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

namespace
{
/// F, the verdict and the mechanism from the static limit: F itself where
/// the program is the FE's problem (fixed walls, associated slip) or the
/// non-dilating wall's dilatancy does not matter, else the bracket.
void take_static_limit(CollapseAnalysis& A, const HopperModel& model, const Geometry& g,
                       const CollapseSettings& settings)
{
  const StaticLimitCheck& sl = A.static_limit;
  A.F_lo = sl.wall_immaterial() ? sl.F_wall : sl.bracket() ? sl.F_lower : sl.F;
  A.F_hi = sl.wall_immaterial() ? sl.F_wall : sl.F;
  A.stands = A.F_lo >= 1.0;
  A.mechanism_field
      = std::make_shared<dolfinx::fem::Function<T>>(model.displacement()->function_space());
  A.mechanism_field->name = "collapse_mechanism";
  std::copy(sl.mechanism->x()->array().begin(), sl.mechanism->x()->array().end(),
            A.mechanism_field->x()->mutable_array().begin());
  A.mechanism = describe_mechanism(model, CellGraph(model), *A.mechanism_field, g,
                                   settings.mass_flow_wall_fraction);
}
} // namespace

std::string static_limit_overrules(const CollapseAnalysis& a)
{
  const StaticLimitCheck& sl = a.static_limit;
  if (a.by_static_limit or !a.associated or a.below_range or !sl.computed)
    return "";
  const std::string search
      = a.search.confirmed
            ? fmt::format("the Newton search's F = {:.3f} (equilibrium at {:.3f}, none at {:.3f})",
                          0.5 * (a.search.lo + a.search.hi), a.search.lo, a.search.hi)
            : fmt::format("the Newton search found equilibrium up to F = {:.3f}", a.search.lo);
  // The search's verdict: it stands where it found equilibrium at F = 1
  // (a bracket that straddles 1, F_lo < 1 < F_hi, collapses).
  const bool collapses = a.search.confirmed ? !(a.search.lo >= 1.0) : a.release_mechanism;
  const double own = sl.own_F();
  if (std::isfinite(own))
  {
    if (!a.search.confirmed)
      return search + ", and beyond it failed without a mechanism: F was not determined";
    if (a.search_shortfall() > kSearchShortfall)
      return fmt::format("{} is {:.1f} % below the static limit's {:.3f}, more than the {:.0f} "
                         "% of the search's path scatter: a stall its collapse criterion took "
                         "for a mechanism",
                         search, 100 * a.search_shortfall(), own, 100 * kSearchShortfall);
    if (collapses and own >= 1.0)
      return fmt::format("{} says it collapses, and the static limit's {:.3f} that it stands: "
                         "a field in equilibrium within the strength exists at F = 1, and the "
                         "search's mechanism below it is a stall",
                         search, own);
    return "";
  }
  if (sl.bracket() and sl.F_lower >= 1.0 and collapses)
    return fmt::format("{} says it collapses, and the static limit's lower end (the wall's "
                       "adhesion alone) {:.3f} that it stands",
                       search, sl.F_lower);
  return "";
}

CollapseAnalysis collapse_outlet(HopperModel& model, LinearSolver& solver,
                                 const NewtonSettings& newton, const Geometry& g,
                                 const CollapseSettings& settings, bool verbose)
{
  dolfinx::common::Timer timer("hopper: collapse analysis");
  CollapseAnalysis A;
  model.set_associated_flow(settings.associated);
  model.set_apex_rounding(settings.apex_rounding);
  A.associated = settings.associated;
  A.apex_rounding = settings.associated ? settings.apex_rounding : 0.0;
  A.newton_max_iterations = settings.criterion.max_iterations;
  A.retry_stalled_steps = settings.retry_stalled_steps;
  A.marginal_factor = settings.marginal_factor;
  HopperIncrement body(model);
  body.retry_stalled_steps = settings.retry_stalled_steps;
  plasticity::StepSettings s;
  // Equilibrium to 1e-8 of the load at most: the case's 1e-9 sits at the
  // round-off floor of the P2 plastic residual on 10^4 cells, and Newton
  // then "fails" at |R| ~ 1e-6 with no mechanism in sight (measured on case
  // 1, 20/5 mm). F's bracket is 0.5 %, far above what this changes.
  s.rtol = std::max(newton.rtol, kCollapseRtol);
  s.max_iterations = settings.criterion.max_iterations;
  s.line_search = settings.line_search;
  s.verbose = verbose;

  // The gate goes: its support becomes a nodal force, ramped from its
  // reaction down to zero in committed steps (halved where Newton fails),
  // at strength factor F = 1. Where that fails (the last step a mechanism
  // twice, or steps below min_release_step), the filled state is restored
  // and the release tried at smaller F (the powder made stronger), down to
  // F_min, so that F < 1 is bracketed too.
  const plasticity::MaterialPoints::Committed filled = model.points().committed();
  auto restore_filled = [&]
  {
    model.points().restore(filled);
    model.set_gate_support(1.0);
    body.reset_to_filled();
  };
  model.set_gate_support(1.0);
  body.commit();
  if (settings.static_limit or settings.search_by_static_limit)
    A.static_limit = static_limit_check(model, verbose, settings.static_limit_bracket);
  if (!settings.associated and A.static_limit.computed)
    A.static_limit.note = "the search's flow rule is the material's (psi < phi): the static "
                          "limit is the associated problem's, an upper bound of the search's";
  const auto t0 = std::chrono::steady_clock::now(); // the gate release's time, without it
  const StaticLimitCheck& sl = A.static_limit;
  if (settings.search_by_static_limit and sl.computed
      and (!sl.bracket() or sl.wall_immaterial() or sl.F < 1.0 or sl.F_lower > 1.0))
  {
    A.by_static_limit = true;
    A.search.confirmed = true;
    take_static_limit(A, model, g, settings);
    A.search.lo = A.F_lo;
    A.search.hi = A.F_hi;
    return A;
  }
  // A failed release step is a mechanism by the search's own criterion
  // (limit_analysis.h), with the released fraction of the gate force as the
  // load parameter.
  const plasticity::CollapseCriterion& crit = settings.criterion;
  auto mechanism = [&](const plasticity::StepReport& r, double released, double step_size)
  {
    const double runaway = (r.max_increment / std::max(body.max_total_displacement(), 1e-300))
                           / (step_size / std::max(released + step_size, 1e-300));
    return !r.non_finite and (!r.linear_solver_failed or r.ill_conditioned)
           and r.plastic_fraction >= crit.min_plastic_fraction and runaway >= crit.runaway_factor;
  };
  auto release = [&](double F) -> bool
  {
    body.set_strength_factor(F);
    double fraction = 1.0, step = settings.release_step;
    int full_release_mechanisms = 0;
    A.release_singular = true; // until a step fails otherwise
    while (fraction > 0)
    {
      const double next = std::max(0.0, fraction - step);
      model.set_gate_support(next);
      const plasticity::StepReport r = body.solve(solver, s);
      const bool collapses = !r.converged and mechanism(r, 1.0 - fraction, fraction - next);
      if (collapses and F >= 1.0)
        A.release_mechanism = true;
      A.gate_release_log.push_back(
          "F = " + std::to_string(F) + ", gate support " + std::to_string(next) + ": "
          + (r.converged ? "converged" : "no convergence") + " in "
          + std::to_string(r.iterations) + " it, plastic " + std::to_string(r.plastic_fraction)
          + ", max increment " + std::to_string(r.max_increment) + " m"
          + (r.converged or r.message.empty() ? "" : " (" + r.message.substr(0, 100) + ")"));
      if (r.converged)
      {
        body.commit();
        fraction = next;
        continue;
      }
      A.release_singular = A.release_singular and r.singular;
      body.rollback();
      model.set_gate_support(fraction);
      // The last step, to no support, was a mechanism from
      // release_mechanisms (2) supports: the powder does not stand at this
      // F without the gate. More, smaller steps towards it would only find
      // how much support it needs, which the search does not use, at
      // Newton's cap each (case 1: 3 more failures, a third of the run).
      // One such mechanism is not trusted: the unconverged iterate of a
      // large step can wander (a chart point, 30 deg / 40 mm, failed the
      // step to no support from 0.25, then took it from 0.125 and stood,
      // F 1.01). A mechanism with support left only halves the step.
      if (collapses and next == 0.0
          and ++full_release_mechanisms >= settings.release_mechanisms)
        return false;
      step *= 0.5;
      if (step < settings.min_release_step)
        return false;
    }
    return true;
  };
  // The mechanism: the last step that did not converge (the bracket's
  // re-test from the final lo when it was confirmed; a release step when
  // even F_min does not stand).
  auto record_mechanism = [&]
  {
    if (body.failed_increment.empty())
      return;
    A.mechanism_field = std::make_shared<dolfinx::fem::Function<T>>(
        model.displacement()->function_space());
    A.mechanism_field->name = "collapse_mechanism";
    auto m = A.mechanism_field->x()->mutable_array();
    std::copy(body.failed_increment.begin(), body.failed_increment.end(), m.begin());
    A.mechanism = describe_mechanism(model, CellGraph(model), *A.mechanism_field, g,
                                     settings.mass_flow_wall_fraction);
  };
  double start = 1.0;
  body.from_predictor = true; // (as in the filling)
  while (!release(start))
  {
    if (start <= settings.F_min)
    {
      A.below_range = true;
      A.F_lo = 0;
      A.F_hi = settings.F_min;
      record_mechanism();
      return A;
    }
    restore_filled();
    start = std::max(settings.F_min, 0.5 * start);
  }
  body.from_predictor = false;
  // Tearing's input: where the committed state is an equilibrium at the
  // powder's own strength (F = 1) with the gate open, which of its cells
  // are on the tension cut-off. Either the release at F = 1 reached it, or
  // the search passes through F = 1 on its way up (its waypoint).
  auto record_cutoff = [&]
  {
    const std::int32_t owned = model.mesh()->topology().index_map(2)->size_local();
    A.tension_cutoff_fraction.assign(owned, 0.0);
    A.cells_at_cutoff = 0;
    for (std::int32_t c : model.active_cells())
      if (c < owned)
      {
        A.tension_cutoff_fraction[c] = model.points().fraction_at_tension_cutoff(c);
        A.cells_at_cutoff += A.tension_cutoff_fraction[c] >= kTornPointFraction;
      }
    MPI_Allreduce(MPI_IN_PLACE, &A.cells_at_cutoff, 1, MPI_INT64_T, MPI_SUM,
                  model.mesh()->comm());
    A.state_at_strength = model.points().committed();
    auto u = model.displacement()->x()->array();
    A.displacement_at_strength.assign(u.begin(), u.end());
  };
  if (start == 1.0)
    record_cutoff();
  A.gate_release_seconds
      = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  body.failed_increment.clear(); // the mechanism is the search's, not the release's
  A.search = plasticity::find_collapse(
      body, solver, [&](double F) { body.set_strength_factor(F); }, start,
      settings.step * start, s, settings.criterion, 1.0,
      [&](double F)
      {
        if (F == 1.0 and A.tension_cutoff_fraction.empty())
          record_cutoff();
      });
  A.F_lo = A.search.lo;
  A.F_hi = A.search.hi;
  A.stands = A.F_lo >= 1.0;
  body.set_strength_factor(A.F_lo); // the state left is the one at F_lo
  body.rollback();
  record_mechanism();
  if (settings.static_limit_overrules)
  {
    A.overruled = static_limit_overrules(A);
    if (!A.overruled.empty())
      take_static_limit(A, model, g, settings);
  }
  return A;
}

CollapseAnalysis collapse_in_rounds(HopperModel& model, LinearSolver& solver,
                                    const NewtonSettings& newton, const Geometry& g,
                                    const CollapseSettings& settings)
{
  MPI_Comm comm = model.mesh()->comm();
  const plasticity::MaterialPoints::Committed filled = model.points().committed();
  const auto u0 = model.displacement()->x()->array();
  const std::vector<T> u_filled(u0.begin(), u0.end());
  auto powder_area = [&]
  {
    double a = 0;
    const std::int32_t owned = model.mesh()->topology().index_map(2)->size_local();
    for (std::int32_t c : model.powder_cells())
      if (c < owned)
        a += cell_shape(*model.mesh(), c).area;
    double sum = 0;
    MPI_Allreduce(&a, &sum, 1, MPI_DOUBLE, MPI_SUM, comm);
    return sum;
  };
  const double filled_area = powder_area();
  std::vector<CollapseRound> history;
  for (int round = 1;; ++round)
  {
    // Each round's mechanism is the one at its limit (the first to go as the
    // strength falls to the real one). After the first round only that
    // mechanism is asked for: a coarser bracket finds it with fewer solves.
    CollapseSettings this_round = settings;
    if (round > 1)
      this_round.criterion.relative_bracket
          = std::max(settings.criterion.relative_bracket, settings.later_round_bracket);
    CollapseAnalysis A = collapse_outlet(model, solver, newton, g, this_round);
    A.rounds_before = history;
    A.filled_area = filled_area;
    A.emptied_fraction = settings.emptied_fraction;
    A.tearing_enabled = settings.tearing;
    A.rest_continues = settings.rest_continues;
    const Mechanism& m = A.mechanism;
    const bool falls = A.verdict_determined() and !A.stands and m.found
                       and (m.pattern == "local" or m.pattern == "funnel flow");
    const bool tears = settings.tearing and A.stands and !A.tension_cutoff_fraction.empty();
    if (!falls and !tears)
      return A;
    if (falls and round >= settings.max_rounds)
    {
      A.rounds_exhausted = settings.max_rounds > 1;
      return A;
    }

    // What falls out: the cells that move in the mechanism, or the cells
    // at the tension cut-off, where they are open to the void (the cavity
    // or the outlet) and every cell of that kind connected to them, with
    // every piece left without support (CellGraph::falling, as in the
    // cascade; a piece that rests on a converging wall stays, and the next
    // round says whether friction holds it).
    // Rank 0 decides for the owned cells; ghosts follow their owners.
    const std::int32_t owned = model.mesh()->topology().index_map(2)->size_local();
    std::vector<double> marked(owned, -1.0);
    for (std::int32_t c : model.active_cells())
      if (c < owned
          and (falls ? m.cell_magnitude[c] >= m.moving_threshold
                     : A.tension_cutoff_fraction[c] >= kTornPointFraction))
        marked[c] = 1.0;
    const CellGraph graph(model);
    const std::vector<std::int32_t> fall
        = graph.falling(model, marked, CascadeMode::region, nullptr, nullptr, true);
    auto marker = std::make_shared<dolfinx::fem::Function<T>>(model.active_flag()->function_space());
    auto mark = marker->x()->mutable_array();
    auto dofmap = marker->function_space()->dofmap();
    for (std::int32_t c : model.active_cells())
      mark[dofmap->cell_dofs(c)[0]] = 1.0;
    std::int64_t fallen = 0;
    double fallen_area = 0, top = 0, half_span = 0;
    bool reaches_top = false;
    for (std::int32_t c : fall)
      if (c < owned)
      {
        mark[dofmap->cell_dofs(c)[0]] = 0.0;
        ++fallen;
        const CellShape shape = cell_shape(*model.mesh(), c);
        fallen_area += shape.area;
        top = std::max(top, shape.y);
        if (shape.y <= 0.25 * g.outlet_width)
          half_span = std::max(half_span, std::abs(shape.x));
      }
    marker->x()->scatter_fwd();
    std::int64_t fallen_all = 0;
    double area_all = 0;
    MPI_Allreduce(&fallen, &fallen_all, 1, MPI_INT64_T, MPI_SUM, comm);
    MPI_Allreduce(&fallen_area, &area_all, 1, MPI_DOUBLE, MPI_SUM, comm);
    if (fallen_all == 0)
    {
      if (falls)
        A.rounds_stop = "no cell of its mechanism is open to the void";
      else
        A.tearing_checked = true; // nothing (more) detaches
      return A;
    }
    if (fallen_all == model.num_active_cells_global())
    {
      A.rounds_stop = falls ? "all the powder falls out" : "all the powder tears off";
      return A;
    }
    if (round >= settings.max_rounds) // (tearing: how much would still tear)
    {
      A.rounds_exhausted = settings.max_rounds > 1;
      A.torn_left = fallen_all;
      return A;
    }
    if (falls)
      history.push_back({A.F_lo, A.F_hi, A.determined() and !A.below_range, A.below_range,
                         m.pattern, m.height, m.width_at_outlet, m.reaches_top, fallen_all,
                         area_all, "", A.static_limit, A.F_by_static_limit()}); // (rest_placed: below)
    else
    {
      top = max_over_ranks(comm, top);
      half_span = max_over_ranks(comm, half_span);
      reaches_top = touches_boundary(model, fall, TOP);
      history.push_back({A.F_lo, A.F_hi, A.determined() and !A.below_range, A.below_range,
                         "tearing", top, 2 * half_span, reaches_top, fallen_all, area_all,
                         "held force", A.static_limit});
    }
    std::vector<std::int32_t> rest;
    for (std::int32_t c : model.active_cells())
      if (mark[dofmap->cell_dofs(c)[0]] > 0.5)
        rest.push_back(c);

    NewtonSettings ns = newton;
    ns.rtol = std::max(newton.rtol, kCollapseRtol);
    // The rest goes on from an equilibrium of the whole body at strength
    // factor F: the action of the cells that left becomes a support force,
    // released in the next round as the gate's was (a sudden loss of that
    // support is one large load step; released in steps, where Newton
    // fails, it is the same loading).
    auto rest_goes_on_from = [&](const plasticity::MaterialPoints::Committed& state,
                                 const std::vector<T>& displacement, double F)
    {
      model.points().restore(state);
      auto u = model.displacement()->x()->mutable_array();
      std::copy(displacement.begin(), displacement.end(), u.begin());
      model.set_active_cells(rest);
      model.set_plastic_parameters(false, F);
      model.refresh_state();
      model.set_gate_support(0.0); // (opens a closed gate; its support is replaced next)
      model.hold_unbalanced_force();
    };
    // Torn cells detach from a body that stands: from the equilibrium at F = 1.
    if (tears)
    {
      rest_goes_on_from(A.state_at_strength, A.displacement_at_strength, 1.0);
      continue;
    }

    // The rest, with its filled history and the gate closed; for associated
    // flow its limit does not depend on the state it starts from
    // (docs/model.md section 15). Without the fallen powder the roof of the
    // cavity is unsupported, gate or not: where it finds no equilibrium at
    // F = 1, it is made stronger (F halved, as in the gate release) until it
    // does; the next round brackets its F.
    const plasticity::MaterialPoints::Committed at_lo = model.points().committed();
    const auto u_lo = model.displacement()->x()->array();
    const std::vector<T> u_at_lo(u_lo.begin(), u_lo.end());
    model.set_active_cells(rest);
    std::string failure;
    if (!settings.rest_continues)
    {
      model.set_gate_closed(true);
      bool found = false;
      for (double F = 1.0; F >= settings.F_min and !found; F *= 0.5)
      {
        // Its history (the cohesion) stays; its stress starts from zero, and
        // the whole weight is the load: the filled stress, cut open at the
        // cavity, is far from any equilibrium of the rest, and would be
        // unloaded in one step (docs/model.md section 16).
        model.points().restore(filled);
        auto u = model.displacement()->x()->mutable_array();
        std::copy(u_filled.begin(), u_filled.end(), u.begin());
        model.refresh_state();
        model.place_cells(rest);
        model.set_plastic_parameters(false, F);
        NewtonReport r = model.solve_from_elastic_predictor(solver, ns);
        if (!r.converged and !r.non_finite) // the weight in steps, as a layer's
        {
          std::copy(u_filled.begin(), u_filled.end(), u.begin());
          model.refresh_state();
          double carried = 0;
          int steps = 1;
          r = solve_in_weight_steps(model, solver, ns, rest, carried, steps);
        }
        found = r.converged;
        failure = r.message.substr(0, 160);
      }
      if (found)
      {
        history.back().rest_placed = "gate closed";
        model.commit_state();
        continue;
      }
    }
    // From this round's equilibrium at F_lo, as after a tearing (its own
    // search then says whether the rest stands, at any F). Where the
    // restart found no equilibrium even stronger, that was the wall
    // friction's Newton (its residual history did not depend on the
    // strength, docs/known_limits.md), not a proof that the rest falls.
    history.back().rest_placed = settings.rest_continues
                                     ? std::string("held force")
                                     : "held force (with the gate closed: " + failure + ")";
    // (The state left is the Newton search's at its lo, also where the
    // static limit overruled its F.)
    rest_goes_on_from(at_lo, u_at_lo, A.below_range ? settings.F_min : A.search.lo);
  }
}

double first_round_factor(const CollapseAnalysis& a, bool& lower_bound)
{
  if (!a.rounds_before.empty()) // it collapsed: its verdict is proven
  {
    const CollapseRound& r = a.rounds_before.front();
    lower_bound = !r.determined and !r.below_range;
    return r.below_range ? NAN : r.determined ? 0.5 * (r.F_lo + r.F_hi) : r.F_lo;
  }
  // Where F is not determined but the verdict is (an equilibrium at F_lo
  // >= 1: it stands; a mechanism when the gate is released at F = 1: it
  // collapses, with F in [F_lo, 1)), F_lo is a lower bound of F and stands
  // in for it.
  lower_bound = !a.determined() and a.verdict_determined();
  return a.determined() and !a.below_range ? a.factor_of_safety() : lower_bound ? a.F_lo : NAN;
}

bool first_round_by_static_limit(const CollapseAnalysis& a)
{
  return a.rounds_before.empty() ? a.F_by_static_limit() : a.rounds_before.front().by_static_limit;
}

int CollapseAnalysis::tearing_rounds() const
{
  return int(std::count_if(rounds_before.begin(), rounds_before.end(),
                           [](const CollapseRound& r) { return r.torn(); }));
}

bool CollapseAnalysis::void_reaches_top() const
{
  return std::any_of(rounds_before.begin(), rounds_before.end(),
                     [](const CollapseRound& r) { return r.reaches_top; });
}

namespace
{
/// "after 2 rounds (12.3 % of the powder fell out, up to 210 mm)" or "".
std::string rounds_text(const CollapseAnalysis& a)
{
  if (a.rounds_before.empty())
    return "";
  double area = 0, height = 0;
  for (const CollapseRound& r : a.rounds_before)
  {
    area += r.fallen_area;
    height = std::max(height, r.dome_height);
  }
  const int n = int(a.rounds_before.size()), torn = a.tearing_rounds(), collapsed = n - torn;
  const std::string kinds
      = torn == 0        ? fmt::format("{} round{} of collapse", n, n > 1 ? "s" : "")
        : collapsed == 0 ? fmt::format("{} round{} of tearing", n, n > 1 ? "s" : "")
                         : fmt::format("{} rounds, {} of collapse and {} of tearing", n,
                                       collapsed, torn);
  return fmt::format("after {} ({:.1f} % of the powder fell out, up to {:.0f} mm over the "
                     "outlet{}), ",
                     kinds, 100 * area / std::max(a.filled_area, 1e-300), 1e3 * height,
                     a.void_reaches_top() ? ": a channel to the top" : "");
}

/// What tearing found, for an analysis that stands ("" if it was not asked).
std::string tearing_text(const CollapseAnalysis& a)
{
  if (!a.rounds_stop.empty()) // (all of it tore off)
    return " No further round: " + a.rounds_stop + ".";
  if (a.torn_left > 0)
    return fmt::format(" {} cells of the cavity's surface are still on the tension cut-off in "
                       "the last round allowed ([opening] max_rounds): more would tear.",
                       a.torn_left);
  if (a.tearing_enabled and a.tension_cutoff_fraction.empty())
    return " Tearing was not checked: no load step reached an equilibrium at F = 1 (F is the "
           "static limit's).";
  if (a.tearing_checked)
    return a.cells_at_cutoff == 0
               ? std::string(" Nothing tears: no cell is on the tension cut-off.")
               : fmt::format(" Nothing tears: of the {} cells on the tension cut-off none is "
                             "open to the void.", a.cells_at_cutoff);
  return "";
}
} // namespace

namespace
{
/// The verdict from F and the mechanism, whichever route found them.
CollapseVerdict collapse_verdict_of_F(const CollapseAnalysis& a)
{
  const Mechanism& m = a.mechanism;
  const std::string shape
      = m.found ? m.why
      : a.below_range and a.release_singular
          ? "no mechanism was recorded: every step of the release met a singular tangent, so "
            "some piece of what is left has no stiffness against a motion (no support: "
            "docs/known_limits.md section 5)"
          : "no mechanism was recorded";
  const std::string before = rounds_text(a);
  double fallen = 0;
  for (const CollapseRound& r : a.rounds_before)
    fallen += r.fallen_area / std::max(a.filled_area, 1e-300);
  if (a.stands and fallen >= a.emptied_fraction)
  {
    // The flow pattern of the rounds: funnel flow if a channel went first.
    const bool channel = std::any_of(a.rounds_before.begin(), a.rounds_before.end(),
                                     [](const CollapseRound& r) { return r.pattern == "funnel flow"; });
    return {channel ? "funnel flow" : "flow",
            fmt::format("{}the hopper emptied: what is left ({:.1f} % of the powder) stands on "
                        "the walls (F {} {:.3f}); at least {:.0f} % fell ([opening] "
                        "mass_flow_fallen_fraction)",
                        before, 100 * (1 - fallen), a.determined() ? "=" : ">=",
                        a.determined() ? a.factor_of_safety() : a.F_lo, 100 * a.emptied_fraction)};
  }
  const std::string stands_outcome = a.void_reaches_top() ? "rat-holing" : "arching";
  const std::string what = a.void_reaches_top() ? "the powder left around the channel"
                           : before.empty()     ? "the powder over the outlet"
                                                : "the powder over the cavity";
  const std::string margin
      = a.F_hi <= a.marginal_factor
            ? fmt::format(" It stands at the margin: no equilibrium at F = {:.3f}, within "
                          "[opening] marginal_factor = {:.2f} of 1 (by default the model's "
                          "own error, docs/known_limits.md), so read it as at the limit, not "
                          "as safe.",
                          a.F_hi, a.marginal_factor)
            : std::string();
  if (a.determined() and !a.below_range and a.stands)
    return {stands_outcome,
            fmt::format("{}{} stands with the gate open: factor of safety F {} >= 1.{}{} "
                        "With its strength divided by F it would fail so: {}",
                        before, what,
                        a.F_by_static_limit() and a.F_lo < a.F_hi
                            ? fmt::format("in [{:.3f}, {:.3f}] (the static limit)", a.F_lo, a.F_hi)
                            : fmt::format("= {:.3f}", a.factor_of_safety()),
                        margin, tearing_text(a), shape)};
  if (a.stands)
    return {stands_outcome,
            fmt::format("{}{} stands with the gate open: it is in equilibrium with its "
                        "strength divided by {:.3f}, so F >= {:.3f} (beyond it Newton failed "
                        "without a confirmed mechanism, so F itself is not determined).{}",
                        before, what, a.F_lo, a.F_lo, tearing_text(a))};
  if (!a.verdict_determined() and !a.rounds_before.empty())
    return {"flow",
            fmt::format("the powder over the outlet collapses (the first round), {}but what "
                        "follows is not determined: the powder over the cavity is in "
                        "equilibrium up to F = {:.3f}, and beyond it Newton failed without a "
                        "mechanism", before, a.F_lo)};
  if (!a.verdict_determined())
    return {"undetermined",
            fmt::format("equilibrium up to F = {:.3f}; beyond it Newton failed without a "
                        "mechanism, so F is not determined", a.F_lo)};
  const std::string F = a.below_range ? fmt::format("F < {:.2f}", a.F_hi)
                        : a.F_by_static_limit() and a.F_lo < a.F_hi
                            ? fmt::format("F in [{:.3f}, {:.3f}] < 1 by the static limit", a.F_lo, a.F_hi)
                        : a.determined() ? fmt::format("F = {:.3f} < 1", a.factor_of_safety())
                                         : std::string("a mechanism when the gate is released");
  const std::string outcome = m.pattern == "mass flow" or m.pattern == "funnel flow"
                                  ? m.pattern
                                  : std::string("flow");
  std::string after;
  if (a.rounds_exhausted)
    after = "; it still collapses in the last round allowed ([opening] max_rounds)";
  else if (!a.rounds_stop.empty())
    after = "; no further round: " + a.rounds_stop;
  return {outcome, fmt::format("{}{} collapses ({}): {}{}", before, what, F, shape, after)};
}
} // namespace

CollapseVerdict collapse_verdict(const CollapseAnalysis& a)
{
  CollapseVerdict v = collapse_verdict_of_F(a);
  if (!a.overruled.empty())
    v.why += fmt::format(". F is the static limit's: {}", a.overruled);
  return v;
}

nlohmann::json to_json(const StaticLimitCheck& r)
{
  return {{"computed", r.computed},
          {"factor_of_safety", r.computed ? nlohmann::json(r.F) : nlohmann::json()},
          {"factor_of_safety_lower", r.bracket() ? nlohmann::json(r.F_lower) : nlohmann::json()},
          {"factor_of_safety_non_dilating_wall",
           r.wall_converged() ? nlohmann::json(r.F_wall) : nlohmann::json()},
          {"non_dilating_wall_steps", r.wall_steps},
          {"non_dilating_wall_history", r.wall_history},
          {"cone_programs", r.programs},
          {"interior_point_iterations", r.iterations},
          {"seconds", r.seconds},
          {"note", r.note}};
}

nlohmann::json to_json(const CollapseAnalysis& a)
{
  const CollapseVerdict v = collapse_verdict(a);
  nlohmann::json j = {{"verdict", v.outcome},
                      {"flow_rule", a.associated ? "associated (psi = phi)"
                                                 : "the material's dilatancy angle"},
                      {"why", v.why},
                      {"newton_max_iterations", a.newton_max_iterations},
                      {"apex_rounding", a.apex_rounding},
                      {"stalled_steps_retried", a.retry_stalled_steps},
                      {"method", "strength reduction (c and tan(phi) divided by F) with the gate open, "
                                 "from the filled state"},
                      {"determined", a.determined()},
                      {"stands", a.verdict_determined() ? nlohmann::json(a.stands)
                                                        : nlohmann::json()},
                      {"factor_of_safety_at_least", a.F_lo},
                      {"release_mechanism_at_F1", a.release_mechanism},
                      {"release_failures_all_singular", a.below_range and a.release_singular},
                      {"factor_of_safety", a.below_range or !a.determined()
                                               ? nlohmann::json()
                                               : nlohmann::json(a.factor_of_safety())},
                      {"bracket", {a.F_lo, a.F_hi}},
                      {"below_range", a.below_range},
                      {"solves", a.search.steps},
                      {"search", a.by_static_limit ? "static limit (no load steps, no Newton)"
                                 : a.overruled.empty()
                                     ? "Newton, load steps in F"
                                     : "Newton, load steps in F; F and the verdict the static "
                                       "limit's (overruled_by_static_limit)"},
                      {"overruled_by_static_limit",
                       a.overruled.empty() ? nlohmann::json() : nlohmann::json(a.overruled)},
                      {"search_bracket", {a.search.lo, a.search.hi}},
                      {"gate_release_seconds", a.gate_release_seconds},
                      {"static_limit", to_json(a.static_limit)},
                      {"search_short_of_static_limit",
                       std::isfinite(a.search_shortfall()) ? nlohmann::json(a.search_shortfall())
                                                           : nlohmann::json()},
                      {"search_seconds", a.search.seconds},
                      {"confirmed", a.search.confirmed},
                      {"confirmed_by_converged_path", a.search.confirmed_by_path},
                      {"path_compliance_ratio", {a.search.path_compliance, a.search.path_compliance_at}},
                      {"unclassified_failures", a.search.unclassified},
                      {"false_brackets", a.search.false_brackets},
                      {"mechanism", to_json(a.mechanism)},
                      {"gate_release", a.gate_release_log},
                      {"log", a.search.log}};
  nlohmann::json rounds = nlohmann::json::array();
  for (const CollapseRound& r : a.rounds_before)
    rounds.push_back({{"bracket", {r.F_lo, r.F_hi}},
                      {"factor_of_safety_determined", r.determined},
                      {"below_range", r.below_range},
                      {"pattern", r.pattern},
                      {"dome_height", r.dome_height},
                      {"dome_width_at_outlet", r.dome_width},
                      {"reaches_top", r.reaches_top},
                      {"fallen_cells", r.fallen_cells},
                      {"fallen_area", r.fallen_area},
                      {"rest_placed", r.rest_placed},
                      {"by_static_limit", r.by_static_limit},
                      {"static_limit", to_json(r.static_limit)}});
  bool bound = false;
  const double F1 = first_round_factor(a, bound);
  j["first_round"] = {{"factor_of_safety", std::isfinite(F1) ? nlohmann::json(F1) : nlohmann::json()},
                      {"lower_bound", bound},
                      {"by_static_limit", first_round_by_static_limit(a)},
                      {"note", "the powder over the outlet as filled: F(B) = 1 of critical-outlet "
                               "and the chart; factor_of_safety above is the last round's"}};
  j["rounds"] = {{"analysed", a.rounds_before.size() + 1},
                 {"collapsed_before", rounds},
                 {"filled_area", a.filled_area},
                 {"void_reaches_top", a.void_reaches_top()},
                 {"collapse_rounds", a.collapse_rounds()},
                 {"tearing_rounds", a.tearing_rounds()},
                 {"exhausted", a.rounds_exhausted},
                 {"rest_after_collapse", a.rest_continues ? "continue" : "restart"},
                 {"stop", a.rounds_stop}};
  j["tearing"] = {{"enabled", a.tearing_enabled},
                  {"cells_at_cutoff_at_F1", a.tension_cutoff_fraction.empty()
                                                ? nlohmann::json()
                                                : nlohmann::json(a.cells_at_cutoff)},
                  {"point_fraction", kTornPointFraction},
                  {"nothing_more_tears", a.tearing_checked},
                  {"cells_left_at_cutoff", a.torn_left}};
  return j;
}

} // namespace hopper
