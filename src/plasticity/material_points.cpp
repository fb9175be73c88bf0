#include "plasticity/material_points.h"

#include <dolfinx/fem/FunctionSpace.h>
#include <dolfinx/fem/utils.h>
#include <dolfinx/mesh/Mesh.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace hopper::plasticity
{
namespace
{
/// Row-major 2D view for Expression::eval.
struct Table
{
  std::vector<double> data;
  std::size_t cols = 0;
  double& operator()(std::size_t i, std::size_t j) { return data[i * cols + j]; }
};

/// nodal = V^-1 (point values) for the DG1 basis 1 - x - y, x, y at the
/// points X (3 x 2, reference coordinates).
std::vector<double> inverse_vandermonde(std::span<const double> X)
{
  double V[3][3];
  for (int q = 0; q < 3; ++q)
  {
    const double x = X[2 * q], y = X[2 * q + 1];
    V[q][0] = 1 - x - y;
    V[q][1] = x;
    V[q][2] = y;
  }
  const double det = V[0][0] * (V[1][1] * V[2][2] - V[1][2] * V[2][1])
                     - V[0][1] * (V[1][0] * V[2][2] - V[1][2] * V[2][0])
                     + V[0][2] * (V[1][0] * V[2][1] - V[1][1] * V[2][0]);
  std::vector<double> inv(9);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
    {
      // inverse = adjugate / det: inv[i][j] = cofactor(j, i) / det
      const int r0 = (j + 1) % 3, r1 = (j + 2) % 3, c0 = (i + 1) % 3, c1 = (i + 2) % 3;
      inv[3 * i + j] = (V[r0][c0] * V[r1][c1] - V[r0][c1] * V[r1][c0]) / det;
    }
  return inv;
}
} // namespace

MaterialPoints::MaterialPoints(std::unique_ptr<dolfinx::fem::Expression<double>> strain,
                               std::shared_ptr<dolfinx::fem::Function<double>> stress,
                               std::shared_ptr<dolfinx::fem::Function<double>> tangent)
    : _strain(std::move(strain)), _stress(std::move(stress)), _tangent(std::move(tangent))
{
  const auto [X, xshape] = _strain->X();
  _npts = static_cast<int>(xshape[0]);
  const int state_dofs = _stress->function_space()->dofmap()->cell_dofs(0).size();
  if (_npts == 1 and state_dofs == 1)
    _vinv = {1.0};
  else if (_npts == 3 and state_dofs == 3)
    _vinv = inverse_vandermonde(X);
  else
    throw std::runtime_error("MaterialPoints: " + std::to_string(_npts)
                             + " strain points for a state field with "
                             + std::to_string(state_dofs) + " dofs per cell");
  auto cmap = _stress->function_space()->mesh()->topology().index_map(2);
  _num_cells = cmap->size_local() + cmap->num_ghosts();
  const std::size_t np = static_cast<std::size_t>(_num_cells) * _npts;
  for (auto* v : {&_sigma_n, &_eps_n, &_ep_n, &_sigma, &_eps, &_dep})
    v->assign(4 * np, 0.0);
  _lambda_n.assign(np, 0.0);
  _dlambda.assign(np, 0.0);
  _ctan.assign(16 * np, 0.0);
  _plastic.assign(np, 0);
  _region.assign(np, 0);
  _el.resize(_num_cells);
  _mc.resize(_num_cells);
  _updated.resize(_num_cells);
  std::iota(_updated.begin(), _updated.end(), 0);
}

void MaterialPoints::set_uniform(const Elastic& el, const MohrCoulomb& mc)
{
  el.validate();
  mc.validate();
  std::fill(_el.begin(), _el.end(), el);
  std::fill(_mc.begin(), _mc.end(), mc);
}

void MaterialPoints::set_cell(std::int32_t cell, const Elastic& el, const MohrCoulomb& mc)
{
  _el[cell] = el;
  _mc[cell] = mc;
}

std::size_t MaterialPoints::update_all()
{
  std::vector<std::int32_t> all(_num_cells);
  std::iota(all.begin(), all.end(), 0);
  return update(all);
}

std::size_t MaterialPoints::update(std::span<const std::int32_t> cells)
{
  _updated.assign(cells.begin(), cells.end());
  if (_updated.empty())
    return 0;
  const std::size_t per_cell = static_cast<std::size_t>(_npts) * 4;
  Table values{std::vector<double>(_updated.size() * per_cell), per_cell};
  _strain->eval(std::span<const std::int32_t>(_updated), values);

  std::size_t plastic = 0;
  for (std::size_t i = 0; i < _updated.size(); ++i)
  {
    const std::int32_t c = _updated[i];
    for (int q = 0; q < _npts; ++q)
    {
      const std::size_t p = static_cast<std::size_t>(c) * _npts + q;
      Vec4 sn, de;
      for (int k = 0; k < 4; ++k)
      {
        _eps[4 * p + k] = values(i, 4 * q + k);
        sn[k] = _sigma_n[4 * p + k];
        de[k] = _eps[4 * p + k] - _eps_n[4 * p + k];
      }
      de[2] = 0.0; // plane strain
      Result r;
      if (_elastic_only)
      {
        r.stress = trial_stress(sn, de, _el[c]);
        r.tangent = elastic_matrix(_el[c]);
      }
      else
        r = hopper::plasticity::update(sn, de, _el[c], _mc[c]);
      for (int k = 0; k < 4; ++k)
      {
        _sigma[4 * p + k] = r.stress[k];
        _dep[4 * p + k] = r.plastic_strain[k];
        for (int j = 0; j < 4; ++j)
          _ctan[16 * p + 4 * k + j] = r.tangent[k][j];
      }
      _dlambda[p] = r.dlambda;
      _plastic[p] = r.region != Region::elastic;
      _region[p] = static_cast<signed char>(r.region);
      plastic += _plastic[p];
    }
  }
  write(_sigma, 4, *_stress, _updated);
  write(_ctan, 16, *_tangent, _updated);
  return plastic;
}

void MaterialPoints::write_tangent(const std::vector<double>& tangent)
{
  write(tangent, 16, *_tangent, _updated);
}

void MaterialPoints::regularise_tangent(double beta)
{
  std::vector<double> blended(_ctan);
  for (std::int32_t c : _updated)
  {
    const Mat4 Ce = elastic_matrix(_el[c]);
    for (int q = 0; q < _npts; ++q)
    {
      double* t = &blended[16 * (static_cast<std::size_t>(c) * _npts + q)];
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
          t[4 * i + j] = (1 - beta) * t[4 * i + j] + beta * Ce[i][j];
    }
  }
  write(blended, 16, *_tangent, _updated);
}

void MaterialPoints::write(const std::vector<double>& values, int ncomp,
                           dolfinx::fem::Function<double>& f,
                           std::span<const std::int32_t> cells)
{
  write_point_values(values, ncomp, _npts, _vinv, f, cells);
}

std::vector<double> point_value_inverse(std::span<const double> X, int npts)
{
  if (npts == 1)
    return {1.0};
  if (npts == 3)
    return inverse_vandermonde(X);
  throw std::runtime_error("point_value_inverse: " + std::to_string(npts)
                           + " points per cell (1 or 3)");
}

void write_point_values(std::span<const double> values, int ncomp, int npts,
                        std::span<const double> vinv, dolfinx::fem::Function<double>& f,
                        std::span<const std::int32_t> cells)
{
  auto x = f.x()->mutable_array();
  auto dofmap = f.function_space()->dofmap();
  const int bs = dofmap->bs();
  if (bs != ncomp)
    throw std::runtime_error("write_point_values: coefficient block size mismatch");
  for (std::int32_t c : cells)
  {
    auto dofs = dofmap->cell_dofs(c);
    const double* v = values.data() + static_cast<std::size_t>(c) * npts * ncomp;
    for (std::size_t j = 0; j < dofs.size(); ++j)
      for (int i = 0; i < ncomp; ++i)
      {
        double s = 0;
        for (int q = 0; q < npts; ++q)
          s += vinv[j * npts + q] * v[q * ncomp + i];
        x[dofs[j] * bs + i] = s;
      }
  }
}

void MaterialPoints::commit()
{
  for (std::int32_t c : _updated)
    for (int q = 0; q < _npts; ++q)
    {
      const std::size_t p = static_cast<std::size_t>(c) * _npts + q;
      for (int k = 0; k < 4; ++k)
      {
        _sigma_n[4 * p + k] = _sigma[4 * p + k];
        _eps_n[4 * p + k] = _eps[4 * p + k];
        _ep_n[4 * p + k] += _dep[4 * p + k];
      }
      _lambda_n[p] += _dlambda[p];
    }
}

void MaterialPoints::place(std::span<const std::int32_t> cells)
{
  for (std::int32_t c : cells)
    for (int q = 0; q < _npts; ++q)
    {
      const std::size_t p = static_cast<std::size_t>(c) * _npts + q;
      for (int k = 0; k < 4; ++k)
      {
        _eps_n[4 * p + k] = _eps[4 * p + k];
        _sigma_n[4 * p + k] = 0.0;
        _ep_n[4 * p + k] = 0.0;
      }
      _lambda_n[p] = 0.0;
    }
}

double MaterialPoints::max_yield_excess(std::span<const std::int32_t> cells) const
{
  double m = -INFINITY;
  for (std::int32_t c : cells)
    for (int q = 0; q < _npts; ++q)
    {
      const std::size_t p = static_cast<std::size_t>(c) * _npts + q;
      const Vec4 s{_sigma_n[4 * p], _sigma_n[4 * p + 1], _sigma_n[4 * p + 2],
                   _sigma_n[4 * p + 3]};
      const YieldValues y = yield_values(s, _mc[c]);
      const Vec3 sp = principal_stresses(s);
      const double scale = std::max({_mc[c].c, std::abs(sp[0]), std::abs(sp[2]), 1.0});
      m = std::max(m, std::max(y.mohr_coulomb, y.tension) / scale);
    }
  return m;
}

double MaterialPoints::fraction_at_tension_cutoff(std::int32_t cell, double tolerance) const
{
  const MohrCoulomb& mc = _mc[cell];
  const double t = mc.tension();
  if (!std::isfinite(t)) // phi = 0 and no cut-off: nothing tears
    return 0.0;
  int on = 0;
  for (int q = 0; q < _npts; ++q)
  {
    const std::size_t p = static_cast<std::size_t>(cell) * _npts + q;
    const Vec3 sp = principal_stresses(
        {_sigma_n[4 * p], _sigma_n[4 * p + 1], _sigma_n[4 * p + 2], _sigma_n[4 * p + 3]});
    const double scale = std::max({mc.c, std::abs(sp[0]), std::abs(sp[2]), 1.0});
    on += sp[0] >= t - tolerance * scale;
  }
  return double(on) / _npts;
}

} // namespace hopper::plasticity
