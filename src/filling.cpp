#include "filling.h"
#include "plasticity/material_points.h"
#include "powder_laws.h"

#include <dolfinx/common/Timer.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

namespace hopper
{
namespace
{
/// What the wall parameters suggest when a filling step fails.
std::string wall_hint(const WallSettings& walls, const Material& material)
{
  if (walls.condition == WallCondition::fixed)
    return "";
  if (walls.theta == 1 and walls.gamma0 < 10)
    return " (symmetric Nitsche, nitsche_theta = 1, is stable only for nitsche_gamma0 large "
           "enough: with " + fmt::format("{:g}", walls.gamma0)
           + " use >= 10, or nitsche_theta = -1, which is stable for any gamma0)";
  const double mu = walls.mu();
  if (mu > material.m)
    return fmt::format(" (the wall friction tan(phi_w) = {:.2f} exceeds the powder's own yield "
                       "gradient m = {:.2f}: the powder would shear inside rather than slide on "
                       "the wall, and static Coulomb friction this large is outside the range "
                       "where a solution is known to exist; [walls] condition = \"fixed\" models "
                       "a wall rougher than the powder)",
                       mu, material.m);
  return "";
}

} // namespace

NewtonReport solve_in_weight_steps(HopperModel& model, LinearSolver& solver,
                                   const NewtonSettings& newton,
                                   const std::vector<std::int32_t>& placed, double& carried,
                                   int& weight_steps)
{
  const auto u = model.displacement()->x()->mutable_array();
  const std::vector<T> u_start(u.begin(), u.end());
  NewtonReport r = model.solve(solver, newton);
  // (Elastic solves, the fixed point's first iterate included, have no
  // path to split: their failures are friction's, HopperModel::solve.)
  if (r.converged or !model.plastic() or model.points().elastic() or !newton.fallbacks
      or r.non_finite)
    return r;
  const plasticity::MaterialPoints::Committed start = model.points().committed();
  MaterialState& m = model.material();
  std::vector<double> rho(placed.size());
  for (std::size_t i = 0; i < placed.size(); ++i)
    rho[i] = m.value(m.rho(), placed[i]);
  auto scale = [&](double f)
  {
    for (std::size_t i = 0; i < placed.size(); ++i)
      m.set_density(placed[i], f * rho[i]);
  };
  auto undo = [&]
  {
    model.points().restore(start);
    std::copy(u_start.begin(), u_start.end(), u.begin());
    model.refresh_state();
  };
  int iterations = r.iterations;
  const double carried_start = carried;
  std::string why = r.message;
  for (int h = 1; h <= kLayerHalvings; ++h)
  {
    const int steps = 1 << h;
    undo();
    carried = carried_start;
    bool ok = true;
    for (int j = 1; j <= steps and ok; ++j)
    {
      const double f = carried_start + (1 - carried_start) * j / steps;
      scale(f);
      r = model.solve(solver, newton);
      iterations += r.iterations;
      ok = r.converged;
      if (ok and j < steps)
      {
        model.commit_state();
        carried = f;
      }
      else if (!ok)
        why += fmt::format("; in {} steps of its weight, step {} did not converge", steps, j);
    }
    scale(1.0);
    if (ok)
    {
      r.iterations = iterations;
      r.message = fmt::format("converged with the layer's weight in {} steps", steps);
      weight_steps = std::max(weight_steps, steps);
      return r;
    }
  }
  undo(); // the state is the last layer's again
  carried = carried_start;
  r.iterations = iterations;
  r.message = why;
  return r;
}


std::vector<int> layer_of_cells(const HopperModel& model, int layers)
{
  const std::vector<double> y = model.cell_heights();
  // Height of the hopper: the highest node of the mesh.
  auto x = model.mesh()->geometry().x();
  double top = 0, bottom = INFINITY;
  for (std::size_t i = 0; i < x.size() / 3; ++i)
  {
    top = std::max(top, x[3 * i + 1]);
    bottom = std::min(bottom, x[3 * i + 1]);
  }
  MPI_Comm comm = model.mesh()->comm();
  MPI_Allreduce(MPI_IN_PLACE, &top, 1, MPI_DOUBLE, MPI_MAX, comm);
  MPI_Allreduce(MPI_IN_PLACE, &bottom, 1, MPI_DOUBLE, MPI_MIN, comm);
  std::vector<int> layer(y.size());
  for (std::size_t c = 0; c < y.size(); ++c)
    layer[c] = std::clamp(static_cast<int>((y[c] - bottom) / (top - bottom) * layers),
                          0, layers - 1);
  return layer;
}

nlohmann::json to_json(const LayerRecord& r)
{
  nlohmann::json j = {{"layer", r.layer},
          {"active_cells", r.active_cells},
          {"fixed_point_iterations", r.fixed_point_iterations},
          {"fixed_point_converged", r.fixed_point_converged},
          {"property_change", r.property_change},
          {"newton_iterations", r.newton_iterations},
          {"clamped_cells", r.clamped_cells},
          {"unconverged_cells", r.unconverged_cells},
          {"weight", r.reactions.weight},
          {"vertical_imbalance", r.reactions.vertical_imbalance()},
          {"seconds", r.seconds}};
  if (std::isfinite(r.max_yield_excess))
    j["plasticity"] = {{"max_yield_excess", r.max_yield_excess},
                       {"yielding_fraction", r.yielding_fraction},
                       {"yielded_fraction", r.yielded_fraction},
                       {"weight_steps", r.weight_steps}};
  return j;
}

FillingResult fill_hopper(HopperModel& model, LinearSolver& solver,
                          const FillingSettings& f, const Material& material,
                          const WallSettings& walls, const NewtonSettings& newton,
                          const std::function<void(const LayerRecord&, bool)>& on_step)
{
  const std::vector<int> layer = layer_of_cells(model, f.layers);
  PowderLaws laws(model, material, f);
  // Cells start (and newly active cells enter) at rho0, E0.
  model.material().set_uniform(material.rho0, material.E0);

  FillingResult result;
  std::vector<std::int32_t> active;
  if (f.air)
  {
    // The source's scheme: every cell is assembled from the start; unfilled
    // cells are a weak, light solid.
    std::vector<std::int32_t> all(layer.size());
    std::iota(all.begin(), all.end(), 0);
    model.set_active_cells(all);
  }
  auto set_cell = [&](std::int32_t cell, double rho, double E)
  { model.material().set_cell(cell, rho, E); };
  for (int k = 0; k < f.layers; ++k)
  {
    const auto start = std::chrono::steady_clock::now();
    std::vector<std::int32_t> placed;
    for (std::size_t cell = 0; cell < layer.size(); ++cell)
      if (layer[cell] == k)
        placed.push_back(static_cast<std::int32_t>(cell));
    active.insert(active.end(), placed.begin(), placed.end());
    if (f.air)
    {
      std::vector<std::int32_t> air;
      for (std::size_t cell = 0; cell < layer.size(); ++cell)
      {
        if (layer[cell] > k)
        {
          air.push_back(static_cast<std::int32_t>(cell));
          set_cell(cell, f.air_density, f.air_modulus);
        }
        else if (layer[cell] == k)
          set_cell(cell, material.rho0, material.E0); // the new layer
      }
      model.set_air_cells(air);
    }
    else
      model.set_active_cells(active);
    if (model.plastic())
      model.place_cells(placed); // stress free on the powder below
    laws.restart();
    // The fraction of the new layer's weight that the committed state
    // carries: 0, until the layer has had to be placed in steps of its
    // weight (solve_in_weight_steps), then the last committed step's.
    double carried = 0;

    LayerRecord rec;
    rec.layer = k + 1;
    rec.active_cells = model.num_powder_cells_global();
    // Fixed point: solve, evaluate the laws, update; the lagged scheme
    // stops after one update (its properties serve the next step).
    const int max_it = f.lagged ? 1 : f.max_iterations;
    for (int it = 1; it <= max_it; ++it)
    {
      // Plasticity: E and c of this iterate. The first iterate of a layer
      // is elastic: the new powder has no strength yet (c of s1_hist = 0),
      // and its elastic stress is the fixed point's first guess of it.
      if (model.plastic())
        model.set_plastic_parameters(it == 1);
      // (A failed plastic solve is restarted from its elastic predictor
      // inside HopperModel::solve, then placed in steps of its weight.)
      const NewtonReport r
          = solve_in_weight_steps(model, solver, newton, placed, carried, rec.weight_steps);
      rec.newton_iterations.push_back(r.iterations);
      if (!r.converged)
      {
        nlohmann::json where = {{"stage", "filling"},
                                {"layer", k + 1},
                                {"layers", f.layers},
                                {"fixed_point_iteration", it},
                                {"newton_iterations", r.iterations},
                                {"residuals", r.residuals},
                                {"reference_norm", r.reference_norm},
                                {"reason", r.message}};
        throw SolveError("filling layer " + std::to_string(k + 1) + " of "
                             + std::to_string(f.layers) + ", fixed-point iteration "
                             + std::to_string(it) + ": " + r.message + wall_hint(walls, material),
                         where);
      }
      // Reactions of the state just solved (before its properties move on).
      rec.reactions = model.reactions();
      model.update_stress();
      const PropertyUpdate u
          = laws.update_properties(f.lagged ? "none" : f.acceleration, f.tolerance);
      if (model.plastic())
        laws.update_cohesion();
      if (u.non_finite > 0)
      {
        const std::string why = "the material laws gave a non-finite density or modulus in "
                                + std::to_string(u.non_finite) + " cells";
        throw SolveError("filling layer " + std::to_string(k + 1) + " of "
                             + std::to_string(f.layers) + ", fixed-point iteration "
                             + std::to_string(it) + ": " + why,
                         {{"stage", "filling"}, {"layer", k + 1}, {"layers", f.layers},
                          {"fixed_point_iteration", it}, {"reason", why}});
      }
      rec.fixed_point_iterations = it;
      rec.property_change = u.change;
      rec.clamped_cells = u.clamped;
      rec.unconverged_cells = u.unconverged;
      if (u.change <= f.tolerance)
      {
        rec.fixed_point_converged = true;
        break;
      }
    }
    if (model.plastic())
    {
      model.commit_state();
      rec.max_yield_excess = model.max_yield_excess();
      const std::array<double, 2> fr = model.plastic_fractions();
      rec.yielding_fraction = fr[0];
      rec.yielded_fraction = fr[1];
    }
    // The stress of the last solve is the step's stress: its history.
    laws.update_history();
    laws.update_K();
    rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!rec.fixed_point_converged and !f.lagged) // lagged: one update by design
    {
      ++result.layers_not_converged;
      result.worst_unconverged_cells = std::max(result.worst_unconverged_cells,
                                                rec.unconverged_cells);
    }
    result.layers.push_back(rec);
    on_step(rec, k + 1 == f.layers);
  }
  return result;
}

FilledState measure_filled_state(const HopperModel& model, const Reactions& reactions,
                                 double gravity)
{
  MPI_Comm comm = model.mesh()->comm();
  const MaterialState& m = model.material();
  auto range = [&](const MaterialState::Field& f)
  {
    std::array<double, 2> r = {INFINITY, -INFINITY};
    for (std::int32_t c : model.powder_cells())
    {
      const double v = m.value(f, c);
      r = {std::min(r[0], v), std::max(r[1], v)};
    }
    MPI_Allreduce(MPI_IN_PLACE, &r[0], 1, MPI_DOUBLE, MPI_MIN, comm);
    MPI_Allreduce(MPI_IN_PLACE, &r[1], 1, MPI_DOUBLE, MPI_MAX, comm);
    return r;
  };
  // Area of the active cells (geometry only).
  auto x = model.mesh()->geometry().x();
  auto dofmap = model.mesh()->geometry().dofmap();
  double area = 0;
  for (std::int32_t c : model.active_cells())
  {
    auto n = dofmap.links(c);
    const double* a = &x[3 * n[0]];
    const double* b = &x[3 * n[1]];
    const double* d = &x[3 * n[2]];
    area += 0.5 * std::abs((b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]));
  }
  MPI_Allreduce(MPI_IN_PLACE, &area, 1, MPI_DOUBLE, MPI_SUM, comm);
  return {range(m.rho()),     range(m.Ex()),       range(m.Ey()),
          range(m.s1_hist()), range(m.cohesion()), reactions.weight / (gravity * area)};
}

} // namespace hopper
