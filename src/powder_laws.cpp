#include "powder_laws.h"
#include "material_laws.h"

#include <dolfinx/common/Timer.h>
#include <dolfinx/fem/utils.h>

#include <algorithm>
#include <cmath>

namespace hopper
{
namespace df = dolfinx::fem;

PowderLaws::PowderLaws(HopperModel& model, const Material& m,
                       const FillingSettings& f)
    : _model(model), _depth(f.anderson_depth)
{
  auto Q = model.cell_space();
  auto field = [&]() { return std::make_shared<df::Function<T>>(Q); };
  _rho_t = field();
  _Ex_t = field();
  _Ey_t = field();
  _clamped = field();
  _s1_new = field();

  auto c = [](double v) { return std::make_shared<const df::Constant<T>>(v); };
  const std::map<std::string, std::shared_ptr<const df::Constant<T>>> constants
      = {{"rho_a", c(m.density_a)}, {"rho_b", c(m.density_b)},
         {"rho0", c(m.rho0)},       {"s_min", c(m.s_min)},
         {"E_a", c(m.modulus_a)},   {"E_b", c(m.modulus_b)},
         {"E0", c(m.E0)},           {"c0", c(m.c0)},
         {"c1", c(m.c1)},
         {"closure_kind", c(f.closure == "orthotropic"    ? 1.0   // forms/material_laws.py
                            : f.closure == "stress_ratio" ? 2.0
                                                          : 0.0)},
         {"max_anisotropy", c(f.max_anisotropy)}};
  const std::map<std::string, std::shared_ptr<const df::Function<T>>> coefficients
      = {{"stress_cell", model.stress()}, {"s1_hist", model.material().s1_hist()}};
  for (ufcx_expression* e :
       {expression_material_laws_rho_new, expression_material_laws_Ex_new,
        expression_material_laws_Ey_new, expression_material_laws_clamped,
        expression_material_laws_s1_hist_new, expression_material_laws_cohesion,
        expression_material_laws_K_ratio, expression_material_laws_cohesion_now})
    _laws.push_back(df::create_expression<T>(*e, coefficients, constants, model.mesh()));
}

void PowderLaws::restart()
{
  _r_prev.clear();
  _have_previous = false;
  _omega = 1.0;
  _x_prev.clear();
  _dx.clear();
  _dr.clear();
}

std::vector<double> PowderLaws::anderson_step(const std::vector<double>& x,
                                              const std::vector<double>& r)
{
  // Anderson (1965) mixing, type II with unit mixing (Walker & Ni 2011):
  // gamma = argmin |r - dR gamma|, x_{k+1} = x + r - (dX + dR) gamma. On the
  // linearised map it is GMRES: the few cells whose plain iteration diverges
  // (docs/orthotropic_closure.md) span few directions, which it captures.
  if (_have_previous)
  {
    std::vector<double> dx(x.size()), dr(x.size());
    for (std::size_t i = 0; i < x.size(); ++i)
    {
      dx[i] = x[i] - _x_prev[i];
      dr[i] = r[i] - _r_prev[i];
    }
    _dx.push_back(std::move(dx));
    _dr.push_back(std::move(dr));
    if (static_cast<int>(_dx.size()) > _depth)
    {
      _dx.erase(_dx.begin());
      _dr.erase(_dr.begin());
    }
  }
  _x_prev = x;
  const std::size_t m = _dr.size();
  std::vector<double> step = r;
  if (m == 0)
    return step;

  // Normal equations of the small least-squares problem (global dot products).
  std::vector<double> a(m * m + m, 0.0); // G (m x m), then b
  for (std::size_t i = 0; i < m; ++i)
  {
    for (std::size_t j = 0; j <= i; ++j)
      for (std::size_t k = 0; k < r.size(); ++k)
        a[i * m + j] += _dr[i][k] * _dr[j][k];
    for (std::size_t k = 0; k < r.size(); ++k)
      a[m * m + i] += _dr[i][k] * r[k];
  }
  MPI_Allreduce(MPI_IN_PLACE, a.data(), static_cast<int>(a.size()), MPI_DOUBLE, MPI_SUM,
                _model.mesh()->comm());
  double diag = 0;
  for (std::size_t i = 0; i < m; ++i)
  {
    for (std::size_t j = 0; j < i; ++j)
      a[j * m + i] = a[i * m + j];
    diag = std::max(diag, a[i * m + i]);
  }
  // Tikhonov regularisation: nearly parallel differences do not blow gamma up.
  for (std::size_t i = 0; i < m; ++i)
    a[i * m + i] += 1e-10 * diag;
  // Gaussian elimination with partial pivoting (m <= 50).
  std::vector<double> gamma(a.begin() + m * m, a.end());
  for (std::size_t c = 0; c < m; ++c)
  {
    std::size_t p = c;
    for (std::size_t i = c + 1; i < m; ++i)
      if (std::abs(a[i * m + c]) > std::abs(a[p * m + c]))
        p = i;
    if (a[p * m + c] == 0)
      return step; // no information in the history: the plain step
    for (std::size_t j = 0; j < m; ++j)
      std::swap(a[c * m + j], a[p * m + j]);
    std::swap(gamma[c], gamma[p]);
    for (std::size_t i = c + 1; i < m; ++i)
    {
      const double l = a[i * m + c] / a[c * m + c];
      for (std::size_t j = c; j < m; ++j)
        a[i * m + j] -= l * a[c * m + j];
      gamma[i] -= l * gamma[c];
    }
  }
  for (std::size_t c = m; c-- > 0;)
  {
    for (std::size_t j = c + 1; j < m; ++j)
      gamma[c] -= a[c * m + j] * gamma[j];
    gamma[c] /= a[c * m + c];
  }
  for (std::size_t j = 0; j < m; ++j)
    for (std::size_t k = 0; k < step.size(); ++k)
      step[k] -= gamma[j] * (_dx[j][k] + _dr[j][k]);
  return step;
}

PropertyUpdate PowderLaws::update_properties(const std::string& acceleration,
                                             double tolerance)
{
  dolfinx::common::Timer timer("hopper: property update");
  const auto& cells = _model.powder_cells();
  _rho_t->interpolate(_laws[0], cells);
  _Ex_t->interpolate(_laws[1], cells);
  _Ey_t->interpolate(_laws[2], cells);
  _clamped->interpolate(_laws[3], cells);

  // Residual of the fixed point in log space, over the owned active cells.
  auto dofmap = _model.cell_space()->dofmap();
  const std::array<std::shared_ptr<df::Function<T>>, 3> current
      = {_model.material()._rho, _model.material()._Ex, _model.material()._Ey};
  const std::array<std::shared_ptr<df::Function<T>>, 3> target = {_rho_t, _Ex_t, _Ey_t};
  std::vector<double> r, x;
  r.reserve(3 * cells.size());
  x.reserve(3 * cells.size());
  double change = 0, clamped = 0;
  std::int64_t non_finite = 0, unconverged = 0;
  for (std::int32_t cell : cells)
  {
    const std::int32_t d = dofmap->cell_dofs(cell)[0];
    double cell_change = 0; // NaN-proof: isfinite below, not std::max
    bool finite = true;
    for (int k = 0; k < 3; ++k)
    {
      r.push_back(std::log(target[k]->x()->array()[d] / current[k]->x()->array()[d]));
      x.push_back(std::log(current[k]->x()->array()[d]));
      finite = finite and std::isfinite(r.back());
      cell_change = std::max(cell_change, std::abs(r.back()));
    }
    change = std::max(change, cell_change);
    non_finite += !finite;
    unconverged += cell_change > tolerance;
    clamped += _clamped->x()->array()[d];
  }
  MPI_Comm comm = _model.mesh()->comm();
  MPI_Allreduce(MPI_IN_PLACE, &change, 1, MPI_DOUBLE, MPI_MAX, comm);
  MPI_Allreduce(MPI_IN_PLACE, &clamped, 1, MPI_DOUBLE, MPI_SUM, comm);
  MPI_Allreduce(MPI_IN_PLACE, &non_finite, 1, MPI_INT64_T, MPI_SUM, comm);
  MPI_Allreduce(MPI_IN_PLACE, &unconverged, 1, MPI_INT64_T, MPI_SUM, comm);
  // (std::max drops a NaN silently: without this count it would pass.)
  if (non_finite > 0)
    return {change, 1.0, static_cast<std::int64_t>(clamped), non_finite, unconverged};

  // The step in log space: Anderson's extrapolation, or omega r with
  // Aitken's omega (1 without acceleration and once within the tolerance).
  std::vector<double> step;
  double omega = 1.0;
  if (acceleration == "anderson" and change > tolerance)
    step = anderson_step(x, r);
  else
  {
    // Aitken (Irons-Tuck): omega_k = -omega_{k-1} r_{k-1}.(r_k - r_{k-1}) / |r_k - r_{k-1}|^2
    // (_have_previous, not the local sizes: a rank may hold no active cell.)
    if (acceleration == "aitken" and change > tolerance and _have_previous)
    {
      double num = 0, den = 0;
      for (std::size_t i = 0; i < r.size(); ++i)
      {
        const double dr = r[i] - _r_prev[i];
        num += _r_prev[i] * dr;
        den += dr * dr;
      }
      MPI_Allreduce(MPI_IN_PLACE, &num, 1, MPI_DOUBLE, MPI_SUM, comm);
      MPI_Allreduce(MPI_IN_PLACE, &den, 1, MPI_DOUBLE, MPI_SUM, comm);
      if (den > 0)
        omega = std::clamp(-_omega * num / den, 0.1, 10.0);
    }
    step.resize(r.size());
    std::transform(r.begin(), r.end(), step.begin(), [omega](double ri) { return omega * ri; });
  }
  _r_prev = r;
  _have_previous = true;
  _omega = omega;

  std::size_t i = 0;
  for (std::int32_t cell : cells)
  {
    const std::int32_t d = dofmap->cell_dofs(cell)[0];
    for (int k = 0; k < 3; ++k, ++i)
      current[k]->x()->mutable_array()[d] *= std::exp(step[i]);
  }
  for (auto& f : current)
    f->x()->scatter_fwd();
  return {change, omega, static_cast<std::int64_t>(clamped), 0, unconverged};
}

void PowderLaws::update_history()
{
  dolfinx::common::Timer timer("hopper: property update");
  const auto& cells = _model.powder_cells();
  _s1_new->interpolate(_laws[4], cells);
  auto h = _model.material()._s1_hist->x()->mutable_array();
  auto s1 = _s1_new->x()->array();
  auto dofmap = _model.cell_space()->dofmap();
  for (std::int32_t cell : cells)
  {
    const std::int32_t d = dofmap->cell_dofs(cell)[0];
    h[d] = s1[d];
  }
  _model.material()._cohesion->interpolate(_laws[5], cells);
}

void PowderLaws::update_cohesion()
{
  dolfinx::common::Timer timer("hopper: property update");
  _model.material()._cohesion->interpolate(_laws[7], _model.powder_cells());
}

void PowderLaws::set_consolidation(const std::vector<std::int32_t>& cells,
                                   const std::vector<double>& s1)
{
  auto h = _model.material()._s1_hist->x()->mutable_array();
  auto dofmap = _model.cell_space()->dofmap();
  for (std::size_t i = 0; i < cells.size(); ++i)
    h[dofmap->cell_dofs(cells[i])[0]] = s1[i];
  _model.material()._cohesion->interpolate(_laws[5], _model.powder_cells());
}

void PowderLaws::update_K()
{
  _model.material()._K->interpolate(_laws[6], _model.powder_cells());
}

} // namespace hopper
