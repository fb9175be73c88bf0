// The material points of an elastoplastic finite-element model: their state
// (stress, strain, plastic strain), the Mohr-Coulomb return mapping run at
// each of them for a displacement iterate, and the stress and tangent
// coefficients the forms read (forms/plasticity.py, forms/plastic_equilibrium.py).
//
// Points: P1 one per triangle (DG0 coefficients); P2 the 3 points of the
// degree-2 rule, stored as DG1 coefficients whose values at those points are
// the point values (nodal = V^-1 point values; DOLFINx 0.5.2 cannot build a
// quadrature space, docs/numerics.md).
//
// Scheme: incremental from the committed state. For an iterate u, at each
// point d_eps = eps(u) - eps_n and sigma = return_map(sigma_n + C d_eps):
// the current state is a function of u and the committed state only, so a
// Newton iteration, a line-search trial or a re-solve with new parameters
// never accumulates anything until commit().
//
// Parameters: E and nu, c, phi, psi and the tensile strength per cell (the
// hopper's moduli and cohesion vary cell by cell).
#pragma once

#include "plasticity/mohr_coulomb.h"

#include <dolfinx/fem/Expression.h>
#include <dolfinx/fem/Function.h>

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace hopper::plasticity
{

/// Weight beta of the elastic tangent in the fallback for a singular
/// consistent tangent, (1 - beta) C_t + beta C_el (a modified Newton
/// direction; convergence then linear at rate ~beta).
constexpr double kTangentBlend = 1e-3;

/// nodal = V^-1 (point values) for a state field with `npts` points per
/// cell at the reference points X (npts x 2): 1 (DG0) or 3 (DG1).
std::vector<double> point_value_inverse(std::span<const double> X, int npts);

/// Write point values (ncomp per point, `npts` points per cell, cell-major
/// over all local cells) of `cells` into a DG0 / DG1 coefficient, so that
/// the coefficient takes exactly those values at the points (`vinv` from
/// point_value_inverse).
void write_point_values(std::span<const double> values, int ncomp, int npts,
                        std::span<const double> vinv, dolfinx::fem::Function<double>& f,
                        std::span<const std::int32_t> cells);

class MaterialPoints
{
public:
  /// `strain`: the expression e(u) at the points (4 components each,
  /// forms/plasticity.py strain_p{k}); `stress` and `tangent`: the 4- and
  /// 16-component coefficients the forms read (DG0 for P1, DG1 for P2).
  MaterialPoints(std::unique_ptr<dolfinx::fem::Expression<double>> strain,
                 std::shared_ptr<dolfinx::fem::Function<double>> stress,
                 std::shared_ptr<dolfinx::fem::Function<double>> tangent);

  int points_per_cell() const { return _npts; }
  /// Cells (local and ghost) the state is kept for.
  std::int32_t num_cells() const { return _num_cells; }

  /// The same parameters in every cell.
  void set_uniform(const Elastic& el, const MohrCoulomb& mc);
  /// Parameters of one cell (validated by the caller: this is the inner loop).
  void set_cell(std::int32_t cell, const Elastic& el, const MohrCoulomb& mc);
  const Elastic& elastic(std::int32_t cell) const { return _el[cell]; }
  const MohrCoulomb& strength(std::int32_t cell) const { return _mc[cell]; }

  /// Elastic only (no return mapping) until switched off: the elastic
  /// predictor of a fixed point whose strength follows the stress.
  void set_elastic(bool elastic) { _elastic_only = elastic; }
  bool elastic() const { return _elastic_only; }

  /// Evaluate the strain of the current displacement at the points of
  /// `cells` (a rank may have none), run the return mapping there, and
  /// write the stress and tangent coefficients. Returns the number of
  /// plastic points. Throws std::invalid_argument for a non-finite trial
  /// stress.
  std::size_t update(std::span<const std::int32_t> cells);
  /// update() on every cell (local and ghost).
  std::size_t update_all();

  /// Accept the current state (after a converged solve) for the same cells.
  void commit();
  /// Newly placed material (a filling layer): stress free in its current
  /// configuration, eps_n = eps(u) and sigma_n = 0 at its points. Call
  /// update() with the new cells included first.
  void place(std::span<const std::int32_t> cells);

  /// The committed state, to come back to after a series of commits.
  struct Committed
  {
    std::vector<double> stress, strain, plastic_strain, multiplier;
  };
  Committed committed() const { return {_sigma_n, _eps_n, _ep_n, _lambda_n}; }
  void restore(const Committed& c)
  {
    _sigma_n = c.stress;
    _eps_n = c.strain;
    _ep_n = c.plastic_strain;
    _lambda_n = c.multiplier;
  }

  // --- state at the points (4 components each; cell-major) ----------------
  const std::vector<double>& stress() const { return _sigma; }              // current
  const std::vector<double>& committed_stress() const { return _sigma_n; }
  const std::vector<double>& plastic_strain() const { return _ep_n; }      // accumulated
  /// The plastic multiplier accumulated per point (committed).
  const std::vector<double>& multiplier() const { return _lambda_n; }
  /// Whether each point yielded in the current (last updated) state.
  const std::vector<char>& plastic() const { return _plastic; }
  const std::vector<signed char>& region() const { return _region; }
  const std::vector<double>& tangent() const { return _ctan; }

  /// Overwrite the tangent coefficient (e.g. a blended fallback tangent).
  void write_tangent(const std::vector<double>& tangent);
  /// Write (1 - beta) C_t + beta C_el as the tangent coefficient: a regular
  /// tangent where the consistent one is singular (points at the apex of a
  /// perfectly plastic surface have none). Newton with it is a modified
  /// Newton; the next update() writes the consistent tangent again.
  void regularise_tangent(double beta);

  /// Largest yield-function value (Mohr-Coulomb or cut-off) of the committed
  /// stresses of `cells` (owned ones: pass them), each relative to the
  /// point's max(c, |s1|, |s3|, 1 Pa), so round-off when the state is
  /// admissible. Local: reduce over ranks yourself.
  double max_yield_excess(std::span<const std::int32_t> cells) const;
  /// The fraction of `cell`'s points whose committed stress is on the
  /// tension cut-off: s1 = t, or s1 = c cot(phi) where the cut-off is the
  /// apex (only the apex itself is then on it), within `tolerance` of the
  /// point's max(c, |s1|, |s3|, 1 Pa). Tearing asks for it.
  double fraction_at_tension_cutoff(std::int32_t cell, double tolerance = 1e-6) const;

private:
  void write(const std::vector<double>& values, int ncomp, dolfinx::fem::Function<double>& f,
             std::span<const std::int32_t> cells);

  std::unique_ptr<dolfinx::fem::Expression<double>> _strain;
  std::shared_ptr<dolfinx::fem::Function<double>> _stress, _tangent;
  int _npts = 1;
  std::int32_t _num_cells = 0;
  std::vector<double> _vinv;  // npts x npts: nodal = vinv * point values
  std::vector<Elastic> _el;
  std::vector<MohrCoulomb> _mc;
  std::vector<std::int32_t> _updated;  // cells of the last update
  // Committed and current point state.
  std::vector<double> _sigma_n, _eps_n, _ep_n, _lambda_n;
  std::vector<double> _sigma, _eps, _ctan, _dep, _dlambda;
  std::vector<char> _plastic;
  std::vector<signed char> _region;
  bool _elastic_only = false;
};

} // namespace hopper::plasticity
