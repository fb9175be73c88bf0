// Filling the hopper layer by layer with the outlet closed (docs/model.md section 5).
//
// The domain is cut into horizontal layers by cell centroid height (so any
// unstructured, graded mesh works). At step k layers 1..k hold powder; each
// step is solved for the total displacement under the full weight of the
// active powder (the source's scheme), with the properties brought to a
// fixed point of the material laws (or lagged one step, as the source did),
// and then the stress history of every cell is updated.
//
// With [model] material = "mohr_coulomb" each step is an INCREMENTAL
// elastoplastic step instead: the new layer is placed stress free on the
// deformed powder below, the return mapping runs from the state committed
// at the end of the previous layer, and the same fixed point moves rho, E
// and the cohesion of every cell (c from max(s1_hist, s1 now), so a cell
// is as strong as its consolidation) until they change by less than the
// tolerance; the converged step is committed. The layers therefore matter
// (plasticity is path dependent; bench/results/plastic_filling.md).
#pragma once

#include "case_config.h"
#include "errors.h"
#include "hopper_model.h"
#include "newton_solver.h"

#include <array>
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace hopper
{

/// What one filling step did.
struct LayerRecord
{
  int layer = 0;                     // 1..n
  std::int64_t active_cells = 0;
  int fixed_point_iterations = 0;
  bool fixed_point_converged = false;
  double property_change = 0;        // last max |d ln E|, |d ln rho|
  std::vector<int> newton_iterations; // per equilibrium solve
  std::int64_t clamped_cells = 0;
  std::int64_t unconverged_cells = 0; // cells still changing by more than the tolerance
  Reactions reactions;
  double seconds = 0;
  // Mohr-Coulomb only (NaN when elastic).
  double max_yield_excess = NAN;     // committed state, relative (round-off)
  double yielding_fraction = NAN;    // material points that yielded in this step
  double yielded_fraction = NAN;     // ... that have yielded in any step
  /// The most steps of its weight the layer was placed in (1: at once;
  /// 2, 4, 8 where Newton failed at once).
  int weight_steps = 1;
};

/// Steps of the weight tried where placed cells fail at once: 2, 4, 8.
constexpr int kLayerHalvings = 3;

/// The equilibrium of cells just placed (a layer; the powder left after a
/// round of the collapse analysis), at their whole weight. Where Newton
/// fails (elastoplastic: from the last state), the weight not yet carried,
/// (1 - carried) of theirs, is applied in 2, 4, 8 committed steps (the
/// placed cells' density scaled), each from the equilibrium of the last:
/// plasticity is incremental, and a smaller increment changes fewer points'
/// state at once. A failed series is undone before the next, finer one.
/// `weight_steps`: raised to the steps of the series that converged.
NewtonReport solve_in_weight_steps(HopperModel& model, LinearSolver& solver,
                                   const NewtonSettings& newton,
                                   const std::vector<std::int32_t>& placed, double& carried,
                                   int& weight_steps);

/// What the filling did, layer by layer.
struct FillingResult
{
  std::vector<LayerRecord> layers;
  /// Layers whose material-law fixed point stopped short of the tolerance
  /// (never counted for the lagged update, which makes one update by design).
  int layers_not_converged = 0;
  std::int64_t worst_unconverged_cells = 0; // the most cells still changing in one layer
  const Reactions& reactions() const { return layers.back().reactions; }
};

/// The filled hopper, measured over the powder cells (all ranks).
struct FilledState
{
  std::array<double, 2> density_range, Ex_range, Ey_range, s1_hist_range, cohesion_range;
  double mean_density = 0; // weight / (g x area of the powder)
};

/// Fill the model's hopper with `material` as `settings` says; `walls` only
/// to explain a failure. After each step `on_step(record, is_last)` is
/// called (output, progress). Throws SolveError if a step cannot be solved;
/// the steps before it have been reported through on_step.
FillingResult fill_hopper(HopperModel& model, LinearSolver& solver,
                          const FillingSettings& settings, const Material& material,
                          const WallSettings& walls, const NewtonSettings& newton,
                          const std::function<void(const LayerRecord&, bool)>& on_step);

/// Ranges of the material state and the mean density after filling.
FilledState measure_filled_state(const HopperModel& model, const Reactions& reactions,
                                 double gravity);

/// Layer index (0-based) of each local cell, by centroid height.
std::vector<int> layer_of_cells(const HopperModel& model, int layers);

nlohmann::json to_json(const LayerRecord& r);

} // namespace hopper
