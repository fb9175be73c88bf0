// One cone program of the static limit: Mehrotra's predictor-corrector
// with Nesterov-Todd scaling on the FE's forms (static_limit.h says what it
// solves, docs/numerics.md why it holds near the optimum).
#include "plasticity/cone_program.h"
#include "mpi_reductions.h"
#include "plasticity/material_points.h"

#include <dolfinx/common/Timer.h>
#include <dolfinx/fem/assembler.h>
#include <dolfinx/fem/petsc.h>
#include <dolfinx/fem/utils.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <numeric>
#include <stdexcept>

namespace hopper::plasticity
{
using cone_program::Table;

namespace
{
/// The interior point's solves with M: refined until ||Mx - b|| <= this
/// (||b|| + ||M|| ||x||), or while a refinement halves the residual. (An
/// inexact direction is corrected by the next iterate's residuals.)
constexpr double kRefinedResidual = 1e-14;
/// Where the end game loses the residuals, the best iterate is accepted if
/// it is within this factor of every tolerance: lambda then to a gap of
/// 1e-4, the secant's own tolerance on lambda (seen in the later rounds of
/// case 1 on M2, where the dual residual grows from 1e-6 at a gap of 3e-5).
constexpr double kBestIterateScore = 100;
/// Refinement steps of the corrector's direction on the full (unreduced)
/// system, at most; none while the reduced solve already satisfies the full
/// system to kKktExact of its right-hand side (relative 1e-15 in the first
/// two thirds of a program, growing to 1e-3 in its last iterations: case 1,
/// M2). The predictor's direction is not refined: it sets only the step to
/// the cones' boundary and the centring (the same iterates and lambda to 6
/// digits on case 1, M2, with 2135 against 1038 solves).
constexpr int kKktRefinements = 2;
constexpr double kKktExact = 1e-13;
/// A program's iterate kept for the next one's warm start: the first with
/// its relative gap and its primal and dual residuals (relative to the
/// cold start's) at most this. A cold program of case 1 (M2) reaches it
/// in 19 of its 33 iterations; the bracket's eight programs then take 154
/// iterations instead of 275 (0.3 and 0.03: 164 and 156). With the gap
/// alone as the criterion the slope's kept iterates still had a dual
/// residual of 0.87, and its programs took more iterations warm than cold.
constexpr double kWarmStartGap = 0.1;

/// The cone's map z = h - G sigma of a point with sin(phi) = sp:
/// z = (2 c cos(phi) - (sxx + syy) sp, sxx - syy, 2 sxy), so
/// G sigma = (sp (sxx + syy), syy - sxx, -2 sxy).
soc::Vec G_times(double sp, const double* s)
{
  return {sp * (s[0] + s[1]), s[1] - s[0], -2 * s[2]};
}
soc::Vec GT_times(double sp, const soc::Vec& z)
{
  return {sp * z[0] - z[1], sp * z[0] + z[1], -2 * z[2]};
}
/// G^-1 as a matrix.
soc::Mat G_inverse(double sp)
{
  return {{{0.5 / sp, -0.5, 0.0}, {0.5 / sp, 0.5, 0.0}, {0.0, 0.0, -0.5}}};
}

double squares(const std::vector<double>& v)
{
  return std::inner_product(v.begin(), v.end(), v.begin(), 0.0);
}

void mark_modified(Vec v)
{
  PetscScalar* a;
  VecGetArray(v, &a);
  VecRestoreArray(v, &a);
}
} // namespace


StaticLimit::Workspace::Workspace(const DiscreteBody& b)
    : f(b.V->dofmap()->index_map, b.V->dofmap()->index_map_bs()),
      y(f), r_p(f), q(f), dy(f), ddy(f), Ry(f), minus_r_p(f), Mf(f), rhs(f), sol(f)
{
  rhs_petsc = dl::la::petsc::create_vector_wrap(rhs);
  VecDuplicate(rhs_petsc, &residual_petsc);
  VecDuplicate(rhs_petsc, &correction_petsc);
  sol_petsc = dl::la::petsc::create_vector_wrap(sol);
  dl::la::SparsityPattern pattern = df::create_sparsity_pattern(*b.stiffness);
  // The dofs no cell of the body reaches (fallen, not yet filled) are
  // supports with a unit diagonal.
  std::vector<std::int32_t> rows(b.V->dofmap()->index_map->size_local());
  std::iota(rows.begin(), rows.end(), 0);
  pattern.insert_diagonal(rows);
  pattern.assemble();
  M = std::make_unique<dl::la::petsc::Matrix>(
      dl::la::petsc::create_matrix(b.V->mesh()->comm(), pattern, "aij"), false);
}
StaticLimit::Workspace::~Workspace()
{
  VecDestroy(&rhs_petsc);
  VecDestroy(&sol_petsc);
  VecDestroy(&residual_petsc);
  VecDestroy(&correction_petsc);
}

StaticLimit::Program::Program(StaticLimit& limit, double F)
    : _body(limit._body), _wall(limit._wall), _weights(limit._weights), _vinv(limit._vinv),
      _support_dofs(limit._support_dofs), _local_cells(limit._local_cells), _S(limit._S),
      _mechanism(limit._mechanism), warm(limit._warm), w(*limit._work), cells(limit._body.cells),
      npts(limit._npts), N(limit._weights.size()), K(limit._wall.size()), nv(limit._wall_vars),
      nc(limit._wall_cones), comm(limit._body.V->mesh()->comm()), h0(N), sp(N),
      hw(nc * K, 0.0), wall_normal(limit._wall_normal), point4(std::size_t(_local_cells) * npts * 4, 0.0),
      strain_values{std::vector<double>(cells.size() * npts * 4), std::size_t(npts) * 4},
      ksp(limit._solver.ksp()),
      held(w.f.array().size(), 0), e_y(3 * N), r_d(3 * N), r_g(3 * N), wr_y(nv * K),
      r_dw(nv * K), r_gw(nc * K), W(N), lam(N), Pm(9 * N),
      tangent(16 * std::size_t(_local_cells) * npts, 0.0), dw(nc * K), lw(nc * K), Pw(4 * K),
      Hw(4 * K), Asig(3 * N), e_dy(3 * N), wr_dy(nv * K), Aw(nv * K), bz_hat(3 * N),
      gw_(nv * K), bzw_hat(nc * K), Rx(3 * N), Rz(3 * N), Rxw(nv * K), Rzw(nc * K), ds(3 * N),
      ds_a(3 * N), dz_a(3 * N), dsw(nc * K), dsw_a(nc * K), dzw_a(nc * K)
{
  MPI_Comm_rank(comm, &rank);
  cones = sum_over_ranks(comm, double(N + K * nc));
  for (std::size_t i = 0; i < cells.size(); ++i)
  {
    const std::int32_t c = cells[i];
    const double phi = std::atan(std::tan(limit._phi[c]) / F);
    for (int q = 0; q < npts; ++q)
    {
      h0[i * npts + q] = 2 * (limit._cohesion[c] / F) * std::cos(phi) / _S;
      sp[i * npts + q] = std::sin(phi);
    }
  }
  // -t_n >= 0, and with friction or adhesion a_w - mu t_n -+ t_t >= 0 (the
  // wall's strength is not reduced); on the Tresca wall of the non-dilating
  // fixed point g_k -+ t_t >= 0 with g_k = a_w - mu t_n^k at each point.
  const bool tresca = !limit._slip_bound.empty();
  const double mu = tresca ? 0.0 : _body.wall_friction;
  const double G[3][2] = {{1, 0}, {mu, 1}, {mu, -1}};
  std::copy(&G[0][0], &G[0][0] + 6, &Gw[0][0]);
  if (nc == 3)
    for (std::size_t k = 0; k < K; ++k)
      hw[nc * k + 1] = hw[nc * k + 2]
          = (tresca ? limit._slip_bound[k] : _body.wall_adhesion) / _S;
  // f / S on the free dofs.
  std::transform(_body.load.begin(), _body.load.end(), w.f.mutable_array().begin(),
                 [&](double x) { return x / _S; });
  zero_supports(w.f);
  f_norm = dl::la::norm(w.f);
  h_norm = std::sqrt(sum_over_ranks(
      comm, std::inner_product(h0.begin(), h0.end(), h0.begin(), 0.0)
                + std::inner_product(hw.begin(), hw.end(), hw.begin(), 0.0)));
  for (std::int32_t d : _support_dofs)
    held[d] = 1;
}


void StaticLimit::Program::zero_supports(dl::la::Vector<T>& v) const
{
  auto a = v.mutable_array();
  for (std::int32_t d : _support_dofs)
    a[d] = 0.0;
}

// A_sigma' v at the points: w_p e(v) (exx, eyy, gamma_xy): strain() gives e(v).
void StaticLimit::Program::strain(const dl::la::Vector<T>& v, std::vector<double>& e)
{
  std::copy(v.array().begin(), v.array().end(), _body.velocity->x()->mutable_array().begin());
  _body.velocity->x()->scatter_fwd();
  Table& t = strain_values;
  _body.strain->eval(std::span<const std::int32_t>(cells), t);
  e.resize(3 * N);
  for (std::size_t p = 0; p < N; ++p)
  {
    e[3 * p] = t.data[4 * p];
    e[3 * p + 1] = t.data[4 * p + 1];
    e[3 * p + 2] = t.data[4 * p + 3];
  }
}

// A_t' v at the wall points: -w (v.n, v.t) (the wall's traction t_n n +
// t_t t acts on the powder: A_t t = -sum w N' t enters the equilibrium as
// the support it gives).
void StaticLimit::Program::wall_rates(const dl::la::Vector<T>& v, std::vector<double>& r) const
{
  r.resize(nv * K);
  auto a = v.array();
  for (std::size_t k = 0; k < K; ++k)
  {
    const WallPoint& P = _wall[k];
    double u[2] = {0, 0};
    for (int j = 0; j < 3; ++j)
      for (int d = 0; d < 2; ++d)
        u[d] += P.N[j] * a[2 * P.dofs[j] + d];
    r[nv * k] = -P.w * (u[0] * P.n[0] + u[1] * P.n[1]);
    if (nv == 2)
      r[nv * k + 1] = -P.w * (u[0] * P.t[0] + u[1] * P.t[1]);
  }
}

// A_sigma x + A_t t on the free dofs (the forms multiply x by w_p).
void StaticLimit::Program::internal_force(const std::vector<double>& x, const std::vector<double>& t,
                                           dl::la::Vector<T>& out)
{
  for (std::size_t i = 0; i < cells.size(); ++i)
    for (int q = 0; q < npts; ++q)
    {
      const std::size_t p = i * npts + q, o = 4 * (std::size_t(cells[i]) * npts + q);
      point4[o] = x[3 * p];
      point4[o + 1] = x[3 * p + 1];
      point4[o + 3] = x[3 * p + 2];
    }
  write_point_values(point4, 4, npts, _vinv, *_body.stress, cells);
  std::fill(out.mutable_array().begin(), out.mutable_array().end(), 0.0);
  df::assemble_vector<T>(out.mutable_array(), *_body.internal_force);
  auto o = out.mutable_array();
  for (std::size_t k = 0; k < K; ++k)
  {
    const WallPoint& P = _wall[k];
    const double tn = t[nv * k], tt = nv == 2 ? t[nv * k + 1] : 0.0;
    for (int j = 0; j < 3; ++j)
      for (int d = 0; d < 2; ++d)
        o[2 * P.dofs[j] + d] -= P.w * P.N[j] * (tn * P.n[d] + tt * P.t[d]);
  }
  out.scatter_rev(std::plus<T>());
  zero_supports(out);
}

// M x = b by the factorisation of this iteration, refined while that
// pays: the backward error of a direct solve is ~ eps ||M|| ||x||, which
// near the optimum is far above eps ||b||.
void StaticLimit::Program::solve_M(const dl::la::Vector<T>& b, dl::la::Vector<T>& x)
{
  dl::common::Timer t("hopper: static limit linear solves");
  std::copy(b.array().begin(), b.array().end(), w.rhs.mutable_array().begin());
  mark_modified(w.rhs_petsc);
  PetscReal b_norm = 0;
  VecNorm(w.rhs_petsc, NORM_2, &b_norm);
  VecSet(w.sol_petsc, 0.0);
  Vec r = w.residual_petsc, dx = w.correction_petsc;
  VecCopy(w.rhs_petsc, r);
  PetscReal r_norm = b_norm, x_norm = 0;
  for (int k = 0; k < 4; ++k)
  {
    if (KSPSolve(ksp, r, dx) != 0)
      throw std::runtime_error("StaticLimit: the linear solve failed in PETSc");
    VecAXPY(w.sol_petsc, 1.0, dx);
    MatMult(w.M->mat(), w.sol_petsc, r);
    VecAYPX(r, -1.0, w.rhs_petsc);
    const PetscReal previous = r_norm;
    VecNorm(r, NORM_2, &r_norm);
    VecNorm(w.sol_petsc, NORM_INFINITY, &x_norm);
    if (!std::isfinite(r_norm))
      throw std::runtime_error("StaticLimit: the interior point's linear solve is not finite");
    if (r_norm <= kRefinedResidual * (b_norm + M_norm * x_norm) or r_norm > 0.5 * previous)
      break;
  }
  worst_backward_error = std::max(worst_backward_error, r_norm / (b_norm + M_norm * x_norm));
  std::copy(w.sol.array().begin(), w.sol.array().end(), x.mutable_array().begin());
  x.scatter_fwd();
}

void StaticLimit::Program::start(bool warm_start)
{
  // --- the starting point: sigma = 0, t = 0, lambda = 0, s = h (pushed
  // inside where it is on the cone's boundary), z = (w_p / A) e (the scale
  // of w_p e(y) for a velocity with f(y) ~ 1), y = 0.
  const double area = sum_over_ranks(comm, std::accumulate(_weights.begin(), _weights.end(), 0.0));
  const double h_mean = sum_over_ranks(comm, std::accumulate(h0.begin(), h0.end(), 0.0))
                        / sum_over_ranks(comm, double(N));
  sig.assign(3 * N, 0.0);
  s.assign(3 * N, 0.0);
  z.assign(3 * N, 0.0);
  tw.assign(nv * K, 0.0);
  sw.resize(nc * K);
  zw.resize(nc * K);
  lambda = 0;
  for (std::size_t p = 0; p < N; ++p)
  {
    s[3 * p] = std::max(h0[p], 1e-2 * h_mean);
    z[3 * p] = _weights[p] / area;
  }
  for (std::size_t k = 0; k < K; ++k)
    for (int i = 0; i < nc; ++i)
    {
      sw[nc * k + i] = std::max(hw[nc * k + i], 1e-2 * h_mean);
      zw[nc * k + i] = _wall[k].w * std::sqrt(area) / area;
    }
  std::fill(w.y.mutable_array().begin(), w.y.mutable_array().end(), 0.0);
  // A warm start: the last program's iterate where its gap and residuals
  // had fallen tenfold, well inside the cones and centred there; the new
  // strength enters as residuals.
  if (warm_start and warm.valid)
  {
    sig = warm.sig; s = warm.s; z = warm.z; tw = warm.tw; sw = warm.sw; zw = warm.zw;
    lambda = warm.lambda;
    std::copy(warm.y.begin(), warm.y.end(), w.y.mutable_array().begin());
    w.y.scatter_fwd();
  }
}

void StaticLimit::Program::measure()
{
  // Residuals: r_d = A' y + G' z + c (the lambda row: -1 - f.y),
  // r_p = A_sigma sigma + A_t t - lambda f, r_g = G x + s - h.
  strain(w.y, e_y);
  wall_rates(w.y, wr_y);
  double rd2 = 0, rg2 = 0;
  gap = 0;
  hz = 0;
  for (std::size_t p = 0; p < N; ++p)
  {
    const soc::Vec gt = GT_times(sp[p], {z[3 * p], z[3 * p + 1], z[3 * p + 2]});
    const soc::Vec gs = G_times(sp[p], &sig[3 * p]);
    for (int i = 0; i < 3; ++i)
    {
      r_d[3 * p + i] = _weights[p] * e_y[3 * p + i] + gt[i];
      r_g[3 * p + i] = gs[i] + s[3 * p + i] - (i == 0 ? h0[p] : 0.0);
      rd2 += r_d[3 * p + i] * r_d[3 * p + i];
      rg2 += r_g[3 * p + i] * r_g[3 * p + i];
      gap += s[3 * p + i] * z[3 * p + i];
    }
    hz += h0[p] * z[3 * p];
  }
  for (std::size_t k = 0; k < K; ++k)
  {
    for (int j = 0; j < nv; ++j)
    {
      double gz = 0;
      for (int i = 0; i < nc; ++i)
        gz += Gw[i][j] * zw[nc * k + i];
      r_dw[nv * k + j] = wr_y[nv * k + j] + gz;
      rd2 += r_dw[nv * k + j] * r_dw[nv * k + j];
    }
    for (int i = 0; i < nc; ++i)
    {
      double gt = 0;
      for (int j = 0; j < nv; ++j)
        gt += Gw[i][j] * tw[nv * k + j];
      r_gw[nc * k + i] = gt + sw[nc * k + i] - hw[nc * k + i];
      rg2 += r_gw[nc * k + i] * r_gw[nc * k + i];
      gap += sw[nc * k + i] * zw[nc * k + i];
      hz += hw[nc * k + i] * zw[nc * k + i];
    }
  }
  rd_lambda = -1 - dl::la::inner_product(w.f, w.y);
  internal_force(sig, tw, w.r_p);
  {
    auto rp = w.r_p.mutable_array();
    auto fa = w.f.array();
    for (std::size_t i = 0; i < rp.size(); ++i)
      rp[i] -= lambda * fa[i];
  }
  rd2 = sum_over_ranks(comm, rd2) + rd_lambda * rd_lambda;
  rg2 = sum_over_ranks(comm, rg2);
  gap = sum_over_ranks(comm, gap);
  hz = sum_over_ranks(comm, hz);
  rp_norm = dl::la::norm(w.r_p);
  primal = std::max(rp_norm / (1 + f_norm), std::sqrt(rg2) / (1 + h_norm));
  dual = std::sqrt(rd2);
  rel_gap = gap / std::max(std::abs(lambda), 1e-6);
}

bool StaticLimit::Program::scale(int it)
{
  // Scaling. Material points: P_p = G^-1 W, so that H_p^-1 = P P' is a Gram
  // matrix (W^2 is never formed: its small eigenvalues would be lost to
  // cancellation near the optimum). Wall points (linear cones): W =
  // diag(d), d = sqrt(s/z); G^ = W^-1 G = Q R, H^-1 = R^-1 R^-T.
  bool left = false;
  for (std::size_t p = 0; p < N and !left; ++p)
  {
    const soc::Vec sp3{s[3 * p], s[3 * p + 1], s[3 * p + 2]};
    const soc::Vec zp{z[3 * p], z[3 * p + 1], z[3 * p + 2]};
    if (!soc::interior(sp3) or !soc::interior(zp))
    {
      message = fmt::format("iterate left the cone at point {} (iteration {})", p, it);
      left = true;
      break;
    }
    W[p] = soc::Scaling::of(sp3, zp);
    lam[p] = W[p].times(zp);
    const soc::Mat Gi = G_inverse(sp[p]);
    double* P = &Pm[9 * p];
    for (int j = 0; j < 3; ++j)
    {
      soc::Vec e{0, 0, 0};
      e[j] = 1;
      const soc::Vec col = W[p].times(e);
      for (int i = 0; i < 3; ++i)
        P[3 * i + j] = Gi[i][0] * col[0] + Gi[i][1] * col[1] + Gi[i][2] * col[2];
    }
    const std::size_t cp = std::size_t(cells[p / npts]) * npts + p % npts;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        tangent[16 * cp + 4 * slot[i] + slot[j]]
            = _weights[p]
              * (P[3 * i] * P[3 * j] + P[3 * i + 1] * P[3 * j + 1] + P[3 * i + 2] * P[3 * j + 2]);
  }
  for (std::size_t k = 0; k < K and !left; ++k)
  {
    double Gh[3][2];
    for (int i = 0; i < nc; ++i)
    {
      const double si = sw[nc * k + i], zi = zw[nc * k + i];
      if (!(si > 0 and zi > 0))
      {
        message = fmt::format("iterate left the wall's cone at point {} (iteration {})", k, it);
        left = true;
        break;
      }
      dw[nc * k + i] = std::sqrt(si / zi);
      lw[nc * k + i] = std::sqrt(si * zi);
      for (int j = 0; j < nv; ++j)
        Gh[i][j] = Gw[i][j] / dw[nc * k + i];
    }
    if (left)
      break;
    double* Pk = &Pw[4 * k];
    double* Hk = &Hw[4 * k];
    double r11 = 0;
    for (int i = 0; i < nc; ++i)
      r11 += Gh[i][0] * Gh[i][0];
    r11 = std::sqrt(r11);
    if (nv == 1)
    {
      Pk[0] = 1 / r11;
      Hk[0] = Pk[0] * Pk[0];
      continue;
    }
    double r12 = 0, r22 = 0;
    for (int i = 0; i < nc; ++i)
      r12 += Gh[i][0] * Gh[i][1] / r11;
    for (int i = 0; i < nc; ++i)
    {
      const double v = Gh[i][1] - r12 * Gh[i][0] / r11;
      r22 += v * v;
    }
    r22 = std::sqrt(r22);
    Pk[0] = 1 / r11;
    Pk[1] = -r12 / (r11 * r22);
    Pk[2] = 0;
    Pk[3] = 1 / r22;
    Hk[0] = Pk[0] * Pk[0] + Pk[1] * Pk[1];
    Hk[1] = Hk[2] = Pk[1] * Pk[3];
    Hk[3] = Pk[3] * Pk[3];
  }
  return !left;
}

void StaticLimit::Program::assemble_M()
{
  write_point_values(tangent, 16, npts, _vinv, *_body.tangent, cells);
  {
    Mat A = w.M->mat();
    MatZeroEntries(A);
    df::assemble_matrix(dl::la::petsc::Matrix::set_block_fn(A, ADD_VALUES), *_body.stiffness,
                        _body.supports);
    // The walls: sum w^2 N' E H^-1 E' N, E = [n t] (its first nv columns).
    if (K > 0)
    {
      auto add = dl::la::petsc::Matrix::set_fn(A, ADD_VALUES);
      std::vector<std::int32_t> rows(6);
      std::vector<T> block(36);
      for (std::size_t k = 0; k < K; ++k)
      {
        const WallPoint& P = _wall[k];
        const double* Hk = &Hw[4 * k];
        double C[2][2];  // E H^-1 E'
        for (int a = 0; a < 2; ++a)
          for (int b = 0; b < 2; ++b)
          {
            const double Ea[2] = {P.n[a], P.t[a]}, Eb[2] = {P.n[b], P.t[b]};
            double v = 0;
            for (int i = 0; i < nv; ++i)
              for (int j = 0; j < nv; ++j)
                v += Ea[i] * Hk[nv == 2 ? 2 * i + j : 0] * Eb[j];
            C[a][b] = v;
          }
        for (int i = 0; i < 3; ++i)
          for (int a = 0; a < 2; ++a)
            rows[2 * i + a] = 2 * P.dofs[i] + a;
        for (int i = 0; i < 6; ++i)
          for (int j = 0; j < 6; ++j)
            block[6 * i + j] = (held[rows[i]] or held[rows[j]])
                                   ? 0.0
                                   : P.w * P.w * P.N[i / 2] * P.N[j / 2] * C[i % 2][j % 2];
        add(rows, rows, block);
      }
    }
    MatAssemblyBegin(A, MAT_FLUSH_ASSEMBLY);
    MatAssemblyEnd(A, MAT_FLUSH_ASSEMBLY);
    df::set_diagonal<T>(dl::la::petsc::Matrix::set_fn(A, INSERT_VALUES), *_body.V,
                        _body.supports);
    MatAssemblyBegin(A, MAT_FINAL_ASSEMBLY);
    MatAssemblyEnd(A, MAT_FINAL_ASSEMBLY);
  }
  KSPSetOperators(ksp, w.M->mat(), w.M->mat());
  MatNorm(w.M->mat(), NORM_INFINITY, &M_norm);
  solve_M(w.f, w.Mf);
  fMf = dl::la::inner_product(w.f, w.Mf);
}

soc::Vec StaticLimit::Program::P_times(std::size_t p, const double* x, bool transpose) const
{
  const double* P = &Pm[9 * p];
  soc::Vec y{};
  for (int i = 0; i < 3; ++i)
    y[i] = transpose ? P[i] * x[0] + P[3 + i] * x[1] + P[6 + i] * x[2]
                     : P[3 * i] * x[0] + P[3 * i + 1] * x[1] + P[3 * i + 2] * x[2];
  return y;
}

// The Newton system
//   A' dy + G' dz = bx (x = sigma, t; the lambda row: -f' dy = bl),
//   A dx - f dlambda = by,  G dx - W^2 dz = bz,
// by elimination in the scaled unknowns zhat = W dz: with bz^ = W^-1 bz,
//   material: zhat = P' (bx - A' dy), dsigma = P (zhat + bz^);
//   walls: dt = H^-1 (bx + G^' bz^ - A' dy), zhat = G^ dt - bz^;
//   M dy + f dlambda = A H^-1 (bx + G' W^-2 bz) - by,  -f' dy = bl.
// Then refined on the full system.
void StaticLimit::Program::kkt_solve(const std::vector<double>& bx, const std::vector<double>& bxw,
                                     double bl, const dl::la::Vector<T>& by,
                                     const std::vector<double>& bz, const std::vector<double>& bzw,
                                     Direction& d, dl::la::Vector<T>& dy)
{
  d.sig.resize(3 * N);
  d.z.resize(3 * N);
  d.zhat.resize(3 * N);
  d.t.resize(nv * K);
  d.zw.resize(nc * K);
  d.zwhat.resize(nc * K);
  for (std::size_t p = 0; p < N; ++p)
  {
    const soc::Vec bh = W[p].times({bz[3 * p], bz[3 * p + 1], bz[3 * p + 2]}, true);
    const soc::Vec t = P_times(p, &bx[3 * p], true);
    const soc::Vec u{t[0] + bh[0], t[1] + bh[1], t[2] + bh[2]};
    const soc::Vec Pu = P_times(p, u.data(), false);
    for (int i = 0; i < 3; ++i)
    {
      bz_hat[3 * p + i] = bh[i];
      Asig[3 * p + i] = Pu[i];
    }
  }
  for (std::size_t k = 0; k < K; ++k)
  {
    double g[2] = {0, 0};
    for (int i = 0; i < nc; ++i)
      bzw_hat[nc * k + i] = bzw[nc * k + i] / dw[nc * k + i];
    for (int j = 0; j < nv; ++j)
    {
      g[j] = bxw[nv * k + j];
      for (int i = 0; i < nc; ++i)
        g[j] += Gw[i][j] / dw[nc * k + i] * bzw_hat[nc * k + i];
      gw_[nv * k + j] = g[j];
    }
    const double* Hk = &Hw[4 * k];
    if (nv == 1)
      Aw[k] = Hk[0] * g[0];
    else
    {
      Aw[2 * k] = Hk[0] * g[0] + Hk[1] * g[1];
      Aw[2 * k + 1] = Hk[2] * g[0] + Hk[3] * g[1];
    }
  }
  internal_force(Asig, Aw, w.q);
  {
    auto qa = w.q.mutable_array();
    auto ba = by.array();
    for (std::size_t i = 0; i < qa.size(); ++i)
      qa[i] -= ba[i];
  }
  solve_M(w.q, dy);
  d.lambda = (bl + dl::la::inner_product(w.f, dy)) / fMf;
  {
    auto da = dy.mutable_array();
    auto mf = w.Mf.array();
    for (std::size_t i = 0; i < da.size(); ++i)
      da[i] -= d.lambda * mf[i];
  }
  dy.scatter_fwd();
  strain(dy, e_dy);
  wall_rates(dy, wr_dy);
  for (std::size_t p = 0; p < N; ++p)
  {
    double a[3];
    for (int i = 0; i < 3; ++i)
      a[i] = bx[3 * p + i] - _weights[p] * e_dy[3 * p + i];
    const soc::Vec dh = P_times(p, a, true);
    const soc::Vec u{dh[0] + bz_hat[3 * p], dh[1] + bz_hat[3 * p + 1], dh[2] + bz_hat[3 * p + 2]};
    const soc::Vec ds_ = P_times(p, u.data(), false);
    const soc::Vec dz_ = W[p].times(dh, true);
    for (int i = 0; i < 3; ++i)
    {
      d.sig[3 * p + i] = ds_[i];
      d.z[3 * p + i] = dz_[i];
      d.zhat[3 * p + i] = dh[i];
    }
  }
  for (std::size_t k = 0; k < K; ++k)
  {
    const double* Hk = &Hw[4 * k];
    double a[2] = {0, 0};
    for (int j = 0; j < nv; ++j)
      a[j] = gw_[nv * k + j] - wr_dy[nv * k + j];
    if (nv == 1)
      d.t[k] = Hk[0] * a[0];
    else
    {
      d.t[2 * k] = Hk[0] * a[0] + Hk[1] * a[1];
      d.t[2 * k + 1] = Hk[2] * a[0] + Hk[3] * a[1];
    }
    for (int i = 0; i < nc; ++i)
    {
      double gt = 0;
      for (int j = 0; j < nv; ++j)
        gt += Gw[i][j] / dw[nc * k + i] * d.t[nv * k + j];
      d.zwhat[nc * k + i] = gt - bzw_hat[nc * k + i];
      d.zw[nc * k + i] = d.zwhat[nc * k + i] / dw[nc * k + i];
    }
  }
}

void StaticLimit::Program::newton(const std::vector<double>& bz, const std::vector<double>& bzw,
                                  int refinements)
{
  for (std::size_t i = 0; i < 3 * N; ++i)
    Rx[i] = -r_d[i];
  for (std::size_t i = 0; i < nv * K; ++i)
    Rxw[i] = -r_dw[i];
  kkt_solve(Rx, Rxw, -rd_lambda, w.r_p_negated(), bz, bzw, d, w.dy);
  for (int refinement = 0; refinement < refinements; ++refinement)
  {
    // Residuals of the full system at (d, dy).
    strain(w.dy, e_dy);
    wall_rates(w.dy, wr_dy);
    for (std::size_t p = 0; p < N; ++p)
    {
      const soc::Vec gz = GT_times(sp[p], {d.z[3 * p], d.z[3 * p + 1], d.z[3 * p + 2]});
      const soc::Vec gs = G_times(sp[p], &d.sig[3 * p]);
      const soc::Vec w2 = W[p].times({d.zhat[3 * p], d.zhat[3 * p + 1], d.zhat[3 * p + 2]});
      for (int i = 0; i < 3; ++i)
      {
        Rx[3 * p + i] = -r_d[3 * p + i] - (_weights[p] * e_dy[3 * p + i] + gz[i]);
        Rz[3 * p + i] = bz[3 * p + i] - (gs[i] - w2[i]);
      }
    }
    for (std::size_t k = 0; k < K; ++k)
    {
      for (int j = 0; j < nv; ++j)
      {
        double gz = 0;
        for (int i = 0; i < nc; ++i)
          gz += Gw[i][j] * d.zw[nc * k + i];
        Rxw[nv * k + j] = -r_dw[nv * k + j] - (wr_dy[nv * k + j] + gz);
      }
      for (int i = 0; i < nc; ++i)
      {
        double gt = 0;
        for (int j = 0; j < nv; ++j)
          gt += Gw[i][j] * d.t[nv * k + j];
        Rzw[nc * k + i] = bzw[nc * k + i] - (gt - dw[nc * k + i] * d.zwhat[nc * k + i]);
      }
    }
    const double Rl = -rd_lambda + dl::la::inner_product(w.f, w.dy);
    internal_force(d.sig, d.t, w.Ry);
    {
      auto ry = w.Ry.mutable_array();
      auto rp = w.r_p.array();
      auto fa = w.f.array();
      for (std::size_t i = 0; i < ry.size(); ++i)
        ry[i] = -rp[i] - (ry[i] - d.lambda * fa[i]);
    }
    const double ry = dl::la::norm(w.Ry);
    const double residual2 = sum_over_ranks(comm, squares(Rx) + squares(Rxw) + squares(Rz)
                                                      + squares(Rzw))
                             + Rl * Rl + ry * ry;
    const double rhs2 = sum_over_ranks(comm, squares(r_d) + squares(r_dw) + squares(bz)
                                                 + squares(bzw))
                        + rd_lambda * rd_lambda + rp_norm * rp_norm;
    if (residual2 <= kKktExact * kKktExact * rhs2)
      break;
    kkt_solve(Rx, Rxw, Rl, w.Ry, Rz, Rzw, c, w.ddy);
    for (std::size_t i = 0; i < 3 * N; ++i)
    {
      d.sig[i] += c.sig[i];
      d.z[i] += c.z[i];
      d.zhat[i] += c.zhat[i];
    }
    for (std::size_t i = 0; i < nv * K; ++i)
      d.t[i] += c.t[i];
    for (std::size_t i = 0; i < nc * K; ++i)
    {
      d.zw[i] += c.zw[i];
      d.zwhat[i] += c.zwhat[i];
    }
    d.lambda += c.lambda;
    auto da = w.dy.mutable_array();
    auto dd = w.ddy.array();
    for (std::size_t i = 0; i < da.size(); ++i)
      da[i] += dd[i];
    w.dy.scatter_fwd();
  }
}

// Longest step in the cones for the slacks and the duals, all ranks.
double StaticLimit::Program::step_length(const std::vector<double>& ds_, const std::vector<double>& dz_,
                                          const std::vector<double>& dsw_,
                                          const std::vector<double>& dzw_) const
{
  double alpha = std::numeric_limits<double>::infinity();
  for (std::size_t p = 0; p < N; ++p)
  {
    alpha = std::min(alpha, soc::max_step({s[3 * p], s[3 * p + 1], s[3 * p + 2]},
                                          {ds_[3 * p], ds_[3 * p + 1], ds_[3 * p + 2]}));
    alpha = std::min(alpha, soc::max_step({z[3 * p], z[3 * p + 1], z[3 * p + 2]},
                                          {dz_[3 * p], dz_[3 * p + 1], dz_[3 * p + 2]}));
  }
  for (std::size_t i = 0; i < nc * K; ++i)
  {
    if (dsw_[i] < 0)
      alpha = std::min(alpha, -sw[i] / dsw_[i]);
    if (dzw_[i] < 0)
      alpha = std::min(alpha, -zw[i] / dzw_[i]);
  }
  return min_over_ranks(comm, alpha);
}

void StaticLimit::Program::step(double step_fraction)
{
  const double mu_c = gap / cones;
  // Predictor (affine scaling): r_c = -lambda o lambda, so W (lambda \ r_c)
  // = -s: bz = -r_g + s, ds = -s - W zhat.
  bz.resize(3 * N);
  bzw.resize(nc * K);
  for (std::size_t i = 0; i < 3 * N; ++i)
    bz[i] = -r_g[i] + s[i];
  for (std::size_t i = 0; i < nc * K; ++i)
    bzw[i] = -r_gw[i] + sw[i];
  newton(bz, bzw, 0);
  for (std::size_t p = 0; p < N; ++p)
  {
    const soc::Vec v = W[p].times({d.zhat[3 * p], d.zhat[3 * p + 1], d.zhat[3 * p + 2]});
    for (int i = 0; i < 3; ++i)
    {
      ds_a[3 * p + i] = -s[3 * p + i] - v[i];
      dz_a[3 * p + i] = d.z[3 * p + i];
    }
  }
  for (std::size_t i = 0; i < nc * K; ++i)
  {
    dsw_a[i] = -sw[i] - dw[i] * d.zwhat[i];
    dzw_a[i] = d.zw[i];
  }
  const double alpha_a = std::min(1.0, step_length(ds_a, dz_a, dsw_a, dzw_a));
  double gap_a = 0;
  for (std::size_t i = 0; i < 3 * N; ++i)
    gap_a += (s[i] + alpha_a * ds_a[i]) * (z[i] + alpha_a * dz_a[i]);
  for (std::size_t i = 0; i < nc * K; ++i)
    gap_a += (sw[i] + alpha_a * dsw_a[i]) * (zw[i] + alpha_a * dzw_a[i]);
  gap_a = sum_over_ranks(comm, gap_a);
  const double sigma_c = std::pow(std::clamp(gap_a / gap, 0.0, 1.0), 3);

  // Corrector: r_c = sigma mu e - lambda o lambda - (W^-1 ds_a) o (W dz_a);
  // bz = -r_g - W (lambda \ r_c), ds = W (lambda \ r_c - zhat).
  lrc.resize(N);
  for (std::size_t p = 0; p < N; ++p)
  {
    const soc::Vec a = W[p].times({ds_a[3 * p], ds_a[3 * p + 1], ds_a[3 * p + 2]}, true);
    const soc::Vec b = W[p].times({dz_a[3 * p], dz_a[3 * p + 1], dz_a[3 * p + 2]});
    const soc::Vec ab = soc::product(a, b), ll = soc::product(lam[p], lam[p]);
    const soc::Vec rc{sigma_c * mu_c - ll[0] - ab[0], -ll[1] - ab[1], -ll[2] - ab[2]};
    lrc[p] = soc::inverse_product(lam[p], rc);
    const soc::Vec Wl = W[p].times(lrc[p]);
    for (int i = 0; i < 3; ++i)
      bz[3 * p + i] = -r_g[3 * p + i] - Wl[i];
  }
  lrcw.resize(nc * K);
  for (std::size_t i = 0; i < nc * K; ++i)
  {
    const double rc = sigma_c * mu_c - lw[i] * lw[i] - dsw_a[i] * dzw_a[i];
    lrcw[i] = rc / lw[i];
    bzw[i] = -r_gw[i] - dw[i] * lrcw[i];
  }
  newton(bz, bzw, kKktRefinements);
  for (std::size_t p = 0; p < N; ++p)
  {
    const soc::Vec v = W[p].times({lrc[p][0] - d.zhat[3 * p], lrc[p][1] - d.zhat[3 * p + 1],
                                   lrc[p][2] - d.zhat[3 * p + 2]});
    for (int i = 0; i < 3; ++i)
      ds[3 * p + i] = v[i];
  }
  for (std::size_t i = 0; i < nc * K; ++i)
    dsw[i] = dw[i] * (lrcw[i] - d.zwhat[i]);
  const double alpha = std::min(1.0, step_fraction * step_length(ds, d.z, dsw, d.zw));
  for (std::size_t i = 0; i < 3 * N; ++i)
  {
    sig[i] += alpha * d.sig[i];
    s[i] += alpha * ds[i];
    z[i] += alpha * d.z[i];
  }
  for (std::size_t i = 0; i < nv * K; ++i)
    tw[i] += alpha * d.t[i];
  for (std::size_t i = 0; i < nc * K; ++i)
  {
    sw[i] += alpha * dsw[i];
    zw[i] += alpha * d.zw[i];
  }
  lambda += alpha * d.lambda;
  {
    auto ya = w.y.mutable_array();
    auto dd = w.dy.array();
    for (std::size_t i = 0; i < ya.size(); ++i)
      ya[i] += alpha * dd[i];
  }
  w.y.scatter_fwd();
}

ConeProgramResult StaticLimit::Program::solve(const ConeProgramSettings& settings)
{
  dl::common::Timer timer("hopper: static limit (cone program)");
  const auto t0 = std::chrono::steady_clock::now();
  start(settings.warm_start);
  bool stored = false;
  double primal0 = 0, dual0 = 0;  // the residuals at the start
  ConeProgramResult result;
  struct Best
  {
    double score = INFINITY, lambda = 0, upper = 0, gap = 0;
    int iteration = 0;
  } best;
  for (int it = 0; it < settings.max_iterations; ++it)
  {
    measure();
    result.lambda = lambda;
    result.upper = hz;  // -(the dual objective) = h' z
    result.iterations = it;
    if (settings.verbose and rank == 0)
      std::cout << fmt::format("    ipm {:3d}: lambda {:.8f} (h.z {:.8f}), primal {:.2e}, "
                               "dual {:.2e}, gap {:.2e}, solves' backward error {:.1e}\n",
                               it, lambda, hz, primal, dual, rel_gap, worst_backward_error);
    worst_backward_error = 0;
    if (primal <= settings.tolerance and dual <= settings.dual_tolerance
        and rel_gap <= settings.gap_tolerance)
    {
      result.optimal = true;
      break;
    }
    // The end game can lose the residuals (the scaling's condition grows as
    // 1/gap): the best iterate so far is kept, and where the residuals have
    // grown a hundredfold from it, the method stops there.
    if (it == 0)
    {
      primal0 = std::max(primal, settings.tolerance);
      dual0 = std::max(dual, settings.dual_tolerance);
    }
    if (!stored and std::max({rel_gap, primal / primal0, dual / dual0}) <= kWarmStartGap)
    {
      warm = {sig, s, z, tw, sw, zw, std::vector<double>(w.y.array().begin(), w.y.array().end()),
              lambda, true};
      stored = true;
    }
    const double score = std::max({primal / settings.tolerance, dual / settings.dual_tolerance,
                                   rel_gap / settings.gap_tolerance});
    if (score < best.score)
      best = {score, lambda, hz, rel_gap, it};
    else if (best.score < 1e3 and std::max(primal / settings.tolerance, dual / settings.dual_tolerance)
                                      > 100 * std::max(best.score, 1.0))
      break;
    if (!scale(it))
    {
      result.message = message;
      break;
    }
    assemble_M();
    step(settings.step_fraction);
    result.iterations = it + 1;
  }
  if (!result.optimal and best.score <= kBestIterateScore)
  {
    // Optimal to a gap of at most kBestIterateScore times the tolerance.
    result.optimal = true;
    result.lambda = best.lambda;
    result.upper = best.upper;
    result.message = fmt::format("the best iterate ({}, gap {:.1e})", best.iteration, best.gap);
  }
  if (!result.optimal and result.message.empty())
    result.message = fmt::format("not optimal after {} interior-point iterations",
                                 result.iterations);
  // The mechanism: v = -y, so that f(v) = 1 (the weight does work on it);
  // the wall's normal traction (Pa) for the non-dilating fixed point. Both
  // of the last iterate, also where an earlier best one was accepted.
  wall_normal.resize(K);
  for (std::size_t k = 0; k < K; ++k)
    wall_normal[k] = tw[nv * k] * _S;
  {
    auto m = _mechanism->x()->mutable_array();
    auto ya = w.y.array();
    for (std::size_t i = 0; i < m.size(); ++i)
      m[i] = -ya[i];
    _mechanism->x()->scatter_fwd();
  }
  result.seconds
      = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

ConeProgramResult StaticLimit::load_factor(double F, const ConeProgramSettings& settings)
{
  Program program(*this, F);
  return program.solve(settings);
}

} // namespace hopper::plasticity
