// The powder's material state, cell by cell (DG0): bulk density, the moduli
// Ex and Ey, the stress history s1_hist and the cohesion that follows from
// it, and the lateral pressure ratio K (a diagnostic). One owner: the forms
// and every stage read it through const access; it changes only through the
// named operations below, and through the material laws (PowderLaws, the
// compaction of the filling stage, docs/model.md section 5).
#pragma once

#include <dolfinx/fem/Function.h>
#include <dolfinx/fem/FunctionSpace.h>
#include <memory>

namespace hopper
{

using T = double;

class MaterialState
{
public:
  /// All fields on the DG0 space `cells`, zero until set.
  explicit MaterialState(std::shared_ptr<const dolfinx::fem::FunctionSpace> cells);

  using Field = std::shared_ptr<const dolfinx::fem::Function<T>>;
  Field rho() const { return _rho; }
  Field Ex() const { return _Ex; }
  Field Ey() const { return _Ey; }
  /// Running maximum of s1 (major principal compressive stress) over the filling.
  Field s1_hist() const { return _s1_hist; }
  /// Cohesion from the history, c = c0 + c1 s1_hist.
  Field cohesion() const { return _cohesion; }
  /// s_h / s_v of the last filling step (diagnostic).
  Field K_ratio() const { return _K; }
  /// One cell's value of a field (local cell index).
  double value(const Field& f, std::int32_t cell) const;

  /// Fresh powder everywhere: density rho, moduli E, no history.
  void set_uniform(double rho, double E);
  /// One cell (local index): density rho, Ex = Ey = E.
  void set_cell(std::int32_t cell, double rho, double E);
  /// The density alone (a layer placed in steps of its weight).
  void set_density(std::int32_t cell, double rho);
  /// One cell's moduli (local index), e.g. an anisotropic state.
  void set_moduli(std::int32_t cell, double Ex, double Ey);
  /// One cell's history (local index): s1_hist and cohesion.
  void set_history(std::int32_t cell, double s1_hist, double cohesion);
  /// Ex, Ey *= factor: the unloading modulus at opening (docs/model.md section 7).
  void scale_moduli(double factor);

private:
  friend class PowderLaws; // the material laws write the fields they evaluate
  std::int32_t dof(std::int32_t cell) const;
  std::shared_ptr<dolfinx::fem::Function<T>> _rho, _Ex, _Ey, _s1_hist, _cohesion, _K;
};

} // namespace hopper
