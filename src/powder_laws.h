// The powder compacts: after each equilibrium solve every active cell's
// density and moduli follow its stress through the material laws
// (forms/material_laws.py), and its stress history (s1_hist, cohesion) is
// kept. The laws are a fixed point E = Phi(E): solved here by relaxed
// iteration in log space, with Aitken's acceleration (the plain iteration
// contracts slowly because E ~ s^0.9) or Anderson's (the orthotropic
// closure has cells where the plain iteration diverges; docs/numerics.md).
#pragma once

#include "case_config.h"
#include "hopper_model.h"

#include <dolfinx/fem/Expression.h>

namespace hopper
{

struct PropertyUpdate
{
  double change = 0;      // max over active cells of |ln target - ln current|
  double relaxation = 1;  // the factor applied to that change
  std::int64_t clamped = 0; // cells whose anisotropy was clamped
  std::int64_t non_finite = 0; // cells whose law gave NaN/Inf (nothing updated then)
  std::int64_t unconverged = 0; // cells whose change exceeds the tolerance
};

class PowderLaws
{
public:
  PowderLaws(HopperModel& model, const Material& material,
             const FillingSettings& settings);

  /// Evaluate the laws from the model's current stress on the active cells
  /// and move rho, Ex, Ey towards them: fully if `acceleration` is "none" or
  /// the change is within `tolerance`, else by Aitken's factor ("aitken") or
  /// to Anderson's extrapolation from the last iterates ("anderson").
  PropertyUpdate update_properties(const std::string& acceleration, double tolerance);
  /// Forget the acceleration's history (the active set changed).
  void restart();
  /// s1_hist = max(s1_hist, s1) and the cohesion, on the active cells.
  void update_history();
  /// The cohesion of a consolidating cell, c(max(s1_hist, s1 of the current
  /// stress)), on the active cells: the strength the elastoplastic filling
  /// uses within a layer (its fixed point moves it with rho and E).
  void update_cohesion();
  /// K = s_h/s_v of the current stress, on the active cells.
  void update_K();
  /// Replace the history of `cells` (local indices) by `s1` (the flow
  /// consolidation of docs/model.md section 15) and recompute the cohesion
  /// of the powder cells from it (the cohesion law of the forms).
  void set_consolidation(const std::vector<std::int32_t>& cells, const std::vector<double>& s1);

private:
  HopperModel& _model;
  std::shared_ptr<dolfinx::fem::Function<T>> _rho_t, _Ex_t, _Ey_t, _clamped, _s1_new;
  std::vector<dolfinx::fem::Expression<T>> _laws; // rho, Ex, Ey, clamped, s1, cohesion, K
  std::vector<double> _r_prev;                    // previous residual (Aitken)
  bool _have_previous = false;
  double _omega = 1.0;
  // Anderson: differences of the iterates and of the residuals (ln rho, ln Ex,
  // ln Ey per owned active cell), newest last, at most _depth of them.
  int _depth;
  std::vector<double> _x_prev;
  std::vector<std::vector<double>> _dx, _dr;
  /// The step x_{k+1} - x_k of Anderson's mixing for the residual r = G(x) - x
  /// at x (both in log space, this rank's part); updates the history.
  std::vector<double> anderson_step(const std::vector<double>& x, const std::vector<double>& r);
};

} // namespace hopper
