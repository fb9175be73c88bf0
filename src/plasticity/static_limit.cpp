#include "plasticity/static_limit.h"
#include "errors.h"
#include "plasticity.h"
#include "plasticity/material_points.h"
#include "plasticity/plastic_problem.h"
#include "plasticity/second_order_cone.h"

#include <dolfinx/common/Timer.h>
#include <dolfinx/fem/assembler.h>
#include <dolfinx/fem/petsc.h>
#include <dolfinx/fem/utils.h>
#include <dolfinx/mesh/Mesh.h>
#include <fmt/format.h>
#include <petscksp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <numeric>
#include <stdexcept>

namespace hopper::plasticity
{
namespace df = dolfinx::fem;
namespace dl = dolfinx;

namespace
{
/// The interior point's solves with M: refined until ||Mx - b|| <= this
/// (||b|| + ||M|| ||x||), or while a refinement halves the residual. (An
/// inexact direction is corrected by the next iterate's residuals.)
constexpr double kRefinedResidual = 1e-14;
/// Refinement steps of each Newton direction on the full (unreduced) system.
constexpr int kKktRefinements = 2;

double sum_over_ranks(MPI_Comm comm, double x)
{
  double y = 0;
  MPI_Allreduce(&x, &y, 1, MPI_DOUBLE, MPI_SUM, comm);
  return y;
}

double min_over_ranks(MPI_Comm comm, double x)
{
  double y = 0;
  MPI_Allreduce(&x, &y, 1, MPI_DOUBLE, MPI_MIN, comm);
  return y;
}

/// Row-major 2D view for Expression::eval.
struct Table
{
  std::vector<double> data;
  std::size_t cols = 0;
  double& operator()(std::size_t i, std::size_t j) { return data[i * cols + j]; }
};

/// |det J| of each of the first `n` cells (affine triangles).
std::vector<double> jacobian_determinants(const dl::mesh::Mesh& mesh, std::int32_t n)
{
  const auto& geometry = mesh.geometry();
  if (geometry.cmap().degree() != 1)
    throw std::runtime_error("StaticLimit: the mesh's cells must be affine triangles");
  auto x = geometry.x();
  const auto& dofmap = geometry.dofmap();
  std::vector<double> det(n);
  for (std::int32_t c = 0; c < n; ++c)
  {
    auto d = dofmap.links(c);
    const double* a = &x[3 * d[0]];
    const double* b = &x[3 * d[1]];
    const double* e = &x[3 * d[2]];
    det[c] = std::abs((b[0] - a[0]) * (e[1] - a[1]) - (e[0] - a[0]) * (b[1] - a[1]));
  }
  return det;
}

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

void mark_modified(Vec v)
{
  PetscScalar* a;
  VecGetArray(v, &a);
  VecRestoreArray(v, &a);
}
} // namespace

std::vector<std::pair<std::string, std::string>> static_limit_solver_options()
{
  return {{"ksp_type", "preonly"}, {"pc_type", "lu"}, {"pc_factor_mat_solver_type", "mumps"},
          {"mat_mumps_icntl_24", "0"}};
}

DiscreteBody plasticity_body(const PlasticProblem& problem, double unit_weight)
{
  const int k = problem.degree();
  const bool p1 = k == 1;
  const std::string suffix = p1 ? "_p1" : "_p2";
  auto V = problem.V();
  auto mesh = problem.mesh();
  DiscreteBody b;
  b.V = V;
  b.supports = problem.bcs();
  auto space = p1 ? functionspace_form_plasticity_F_p1 : functionspace_form_plasticity_F_p2;
  auto space_J = p1 ? functionspace_form_plasticity_J_p1 : functionspace_form_plasticity_J_p2;
  auto S = std::make_shared<df::FunctionSpace>(
      df::create_functionspace(space, "stress" + suffix, mesh));
  auto C = std::make_shared<df::FunctionSpace>(
      df::create_functionspace(space_J, "tangent" + suffix, mesh));
  b.stress = std::make_shared<df::Function<T>>(S);
  b.tangent = std::make_shared<df::Function<T>>(C);
  b.velocity = std::make_shared<df::Function<T>>(V);
  b.velocity->name = "collapse velocity";
  auto gamma = std::make_shared<df::Constant<T>>(0.0);
  auto zero = std::make_shared<df::Constant<T>>(0.0);
  const std::map<std::string, std::shared_ptr<const df::Function<T>>> coeffs
      = {{"u" + suffix, b.velocity}, {"stress" + suffix, b.stress}, {"tangent" + suffix, b.tangent}};
  const std::map<std::string, std::shared_ptr<const df::Constant<T>>> constants
      = {{"gamma_w", gamma}, {"pressure", zero}, {"E", zero}, {"nu", zero}};
  auto make = [&](ufcx_form* form)
  {
    std::vector<std::shared_ptr<const df::FunctionSpace>> spaces(form->rank, V);
    return std::make_shared<df::Form<T>>(
        df::create_form<T>(*form, spaces, coeffs, constants, {}, mesh));
  };
  b.internal_force = make(p1 ? form_plasticity_F_p1 : form_plasticity_F_p2);
  b.stiffness = make(p1 ? form_plasticity_J_p1 : form_plasticity_J_p2);
  auto load = make(p1 ? form_plasticity_Fext_p1 : form_plasticity_Fext_p2);
  b.strain = std::make_shared<df::Expression<T>>(df::create_expression<T>(
      *(p1 ? expression_plasticity_strain_p1 : expression_plasticity_strain_p2),
      {{"u" + suffix, b.velocity}}, {}, mesh));
  // The weight alone (gamma_w is the internal force's constant too: back to
  // zero after).
  gamma->value[0] = unit_weight;
  dl::la::Vector<T> f(V->dofmap()->index_map, V->dofmap()->index_map_bs());
  df::assemble_vector<T>(f.mutable_array(), *load);
  f.scatter_rev(std::plus<T>());
  gamma->value[0] = 0.0;
  b.load.assign(f.array().begin(), f.array().end());
  return b;
}

/// The iterates and linear algebra of the interior-point method.
class StaticLimit::Workspace
{
public:
  explicit Workspace(const DiscreteBody& b)
      : f(b.V->dofmap()->index_map, b.V->dofmap()->index_map_bs()),
        y(f), r_p(f), q(f), dy(f), ddy(f), Ry(f), minus_r_p(f), Mf(f), rhs(f), sol(f)
  {
    rhs_petsc = dl::la::petsc::create_vector_wrap(rhs);
    sol_petsc = dl::la::petsc::create_vector_wrap(sol);
    dl::la::SparsityPattern pattern = df::create_sparsity_pattern(*b.stiffness);
    pattern.assemble();
    M = std::make_unique<dl::la::petsc::Matrix>(
        dl::la::petsc::create_matrix(b.V->mesh()->comm(), pattern, "aij"), false);
  }
  ~Workspace()
  {
    VecDestroy(&rhs_petsc);
    VecDestroy(&sol_petsc);
  }
  dl::la::Vector<T> f, y, r_p, q, dy, ddy, Ry, minus_r_p, Mf, rhs, sol;
  const dl::la::Vector<T>& r_p_negated()
  {
    auto m = minus_r_p.mutable_array();
    auto r = r_p.array();
    for (std::size_t i = 0; i < m.size(); ++i)
      m[i] = -r[i];
    return minus_r_p;
  }
  Vec rhs_petsc = nullptr, sol_petsc = nullptr;
  std::unique_ptr<dl::la::petsc::Matrix> M;
};

StaticLimit::StaticLimit(DiscreteBody body, std::vector<double> cohesion,
                         std::vector<double> phi, double stress_scale, LinearSolver& solver)
    : _body(std::move(body)), _cohesion(std::move(cohesion)), _phi(std::move(phi)),
      _S(stress_scale), _solver(solver)
{
  auto mesh = _body.V->mesh();
  _owned_cells = mesh->topology().index_map(2)->size_local();
  if (std::int32_t(_cohesion.size()) < _owned_cells or std::int32_t(_phi.size()) < _owned_cells)
    throw std::invalid_argument("StaticLimit: cohesion and phi are needed for every owned cell");
  for (std::int32_t c = 0; c < _owned_cells; ++c)
    if (!(_phi[c] > 0 and _phi[c] < M_PI / 2) or !(_cohesion[c] >= 0))
      throw std::invalid_argument(fmt::format(
          "StaticLimit: cell {}: phi = {} rad, c = {} Pa: the cone program needs "
          "0 < phi < pi/2 and c >= 0",
          c, _phi[c], _cohesion[c]));
  if (!(_S > 0))
    throw std::invalid_argument("StaticLimit: the stress scale must be positive");
  const auto [X, shape] = _body.strain->X();
  _npts = static_cast<int>(shape[0]);
  _vinv = point_value_inverse(X, _npts);
  // The rule's weights on the reference cell: it integrates the point-state
  // field exactly, so sum_q w_q phi_j(X_q) = int phi_j = 1/6 (DG1; DG0: 1/2).
  std::vector<double> wq(_npts, _npts == 1 ? 0.5 : 0.0);
  if (_npts == 3)
    for (int q = 0; q < 3; ++q)
      for (int j = 0; j < 3; ++j)
        wq[q] += _vinv[j * 3 + q] / 6.0;
  const std::vector<double> det = jacobian_determinants(*mesh, _owned_cells);
  _weights.resize(std::size_t(_owned_cells) * _npts);
  for (std::int32_t c = 0; c < _owned_cells; ++c)
    for (int q = 0; q < _npts; ++q)
      _weights[std::size_t(c) * _npts + q] = wq[q] * det[c];
  for (const auto& bc : _body.supports)
  {
    const auto [dofs, n_owned] = bc->dof_indices();
    _support_dofs.insert(_support_dofs.end(), dofs.begin(), dofs.end());
  }
  _mechanism = std::make_shared<df::Function<T>>(_body.V);
  _mechanism->name = "collapse mechanism";
  _work = std::make_unique<Workspace>(_body);
}

StaticLimit::~StaticLimit() = default;

ConeProgramResult StaticLimit::load_factor(double F, const ConeProgramSettings& settings)
{
  dl::common::Timer timer("hopper: static limit (cone program)");
  const auto start = std::chrono::steady_clock::now();
  MPI_Comm comm = _body.V->mesh()->comm();
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  Workspace& w = *_work;
  const std::size_t N = _weights.size();
  const double N_all = sum_over_ranks(comm, double(N));
  const int npts = _npts;
  std::vector<std::int32_t> cells(_owned_cells);
  std::iota(cells.begin(), cells.end(), 0);

  // The reduced strength per point: h_p = (2 c cos(phi) / S, 0, 0), sin(phi).
  std::vector<double> h0(N), sp(N);
  for (std::int32_t c = 0; c < _owned_cells; ++c)
  {
    const double phi = std::atan(std::tan(_phi[c]) / F);
    for (int q = 0; q < npts; ++q)
    {
      h0[c * npts + q] = 2 * (_cohesion[c] / F) * std::cos(phi) / _S;
      sp[c * npts + q] = std::sin(phi);
    }
  }
  // f / S on the free dofs.
  auto zero_supports = [&](dl::la::Vector<T>& v)
  {
    auto a = v.mutable_array();
    for (std::int32_t d : _support_dofs)
      a[d] = 0.0;
  };
  std::transform(_body.load.begin(), _body.load.end(), w.f.mutable_array().begin(),
                 [&](double x) { return x / _S; });
  zero_supports(w.f);
  const double f_norm = dl::la::norm(w.f);
  const double h_norm = std::sqrt(sum_over_ranks(
      comm, std::inner_product(h0.begin(), h0.end(), h0.begin(), 0.0)));

  // --- operators on point fields (3 components per owned point) ---------------
  // e(v) at the points: (exx, eyy, gamma_xy).
  auto strain = [&](const dl::la::Vector<T>& v, std::vector<double>& e)
  {
    std::copy(v.array().begin(), v.array().end(), _body.velocity->x()->mutable_array().begin());
    _body.velocity->x()->scatter_fwd();
    Table t{std::vector<double>(cells.size() * npts * 4), std::size_t(npts) * 4};
    _body.strain->eval(std::span<const std::int32_t>(cells), t);
    e.resize(3 * N);
    for (std::size_t p = 0; p < N; ++p)
    {
      e[3 * p] = t.data[4 * p];
      e[3 * p + 1] = t.data[4 * p + 1];
      e[3 * p + 2] = t.data[4 * p + 3];
    }
  };
  // A_sigma x = int x . e(v) dx (the forms multiply by w_p), free dofs.
  std::vector<double> point4;
  auto internal_force = [&](const std::vector<double>& x, dl::la::Vector<T>& out)
  {
    point4.assign(4 * N, 0.0);
    for (std::size_t p = 0; p < N; ++p)
    {
      point4[4 * p] = x[3 * p];
      point4[4 * p + 1] = x[3 * p + 1];
      point4[4 * p + 3] = x[3 * p + 2];
    }
    write_point_values(point4, 4, npts, _vinv, *_body.stress, cells);
    std::fill(out.mutable_array().begin(), out.mutable_array().end(), 0.0);
    df::assemble_vector<T>(out.mutable_array(), *_body.internal_force);
    out.scatter_rev(std::plus<T>());
    zero_supports(out);
  };
  // M x = b by the factorisation of this iteration, refined: near the
  // optimum the scaling makes M ill-conditioned (the points at the yield
  // surface and those inside it differ by many orders), and a direct solve
  // then loses digits that a few refinement steps recover.
  KSP ksp = _solver.ksp();
  double worst_backward_error = 0;
  auto solve_M = [&](const dl::la::Vector<T>& b, dl::la::Vector<T>& x)
  {
    dl::common::Timer t("hopper: static limit linear solves");
    std::copy(b.array().begin(), b.array().end(), w.rhs.mutable_array().begin());
    mark_modified(w.rhs_petsc);
    PetscReal b_norm = 0;
    VecNorm(w.rhs_petsc, NORM_2, &b_norm);
    VecSet(w.sol_petsc, 0.0);
    Vec r, dx;
    VecDuplicate(w.rhs_petsc, &r);
    VecDuplicate(w.rhs_petsc, &dx);
    VecCopy(w.rhs_petsc, r);
    // Refined while that pays: the backward error of a direct solve is
    // ~ eps ||M|| ||x||, which near the optimum is far above eps ||b||.
    PetscReal r_norm = b_norm, M_norm = 0, x_norm = 0;
    MatNorm(w.M->mat(), NORM_INFINITY, &M_norm);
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
    VecDestroy(&r);
    VecDestroy(&dx);
    worst_backward_error = std::max(worst_backward_error, r_norm / (b_norm + M_norm * x_norm));
    std::copy(w.sol.array().begin(), w.sol.array().end(), x.mutable_array().begin());
    x.scatter_fwd();
  };

  // --- the starting point: sigma = 0, lambda = 0, s = h (pushed inside where
  // c = 0), z = (w_p / A) e (the scale of w_p e(y) for a velocity with f(y) ~ 1),
  // y = 0.
  const double area = sum_over_ranks(comm, std::accumulate(_weights.begin(), _weights.end(), 0.0));
  double h_mean = sum_over_ranks(comm, std::accumulate(h0.begin(), h0.end(), 0.0)) / N_all;
  std::vector<double> sig(3 * N, 0.0), s(3 * N, 0.0), z(3 * N, 0.0);
  double lambda = 0;
  for (std::size_t p = 0; p < N; ++p)
  {
    s[3 * p] = std::max(h0[p], 1e-2 * h_mean);
    z[3 * p] = _weights[p] / area;
  }
  std::fill(w.y.mutable_array().begin(), w.y.mutable_array().end(), 0.0);

  std::vector<double> e_y(3 * N), r_d(3 * N), r_g(3 * N), dsig(3 * N),
      ds(3 * N), dz(3 * N), Pm(9 * N), tangent(16 * N, 0.0), Asig_tmp(3 * N), e_dy(3 * N),
      ds_a(3 * N), dz_a(3 * N);
  std::vector<soc::Scaling> W(N);
  std::vector<soc::Vec> lam(N);

  ConeProgramResult result;
  for (int it = 0; it < settings.max_iterations; ++it)
  {
    // Residuals: r_d = A' y + G' z + c (sigma part; lambda part -1 - f.y),
    // r_p = A_sigma sigma - lambda f, r_g = G sigma + s - h.
    strain(w.y, e_y);
    double rd2 = 0, rg2 = 0, gap = 0, hz = 0;
    for (std::size_t p = 0; p < N; ++p)
    {
      const soc::Vec zp{z[3 * p], z[3 * p + 1], z[3 * p + 2]};
      const soc::Vec gt = GT_times(sp[p], zp);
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
    const double rd_lambda = -1 - dl::la::inner_product(w.f, w.y);
    internal_force(sig, w.r_p);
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
    const double rp_norm = dl::la::norm(w.r_p);
    const double primal = std::max(rp_norm / (1 + f_norm), std::sqrt(rg2) / (1 + h_norm));
    const double dual = std::sqrt(rd2);
    const double rel_gap = gap / std::max(std::abs(lambda), 1e-6);
    result.lambda = lambda;
    result.upper = hz;  // -(dual objective) = h' z
    result.iterations = it;
    if (settings.verbose and rank == 0)
      std::cout << fmt::format("    ipm {:3d}: lambda {:.8f} (h.z {:.8f}), primal {:.2e}, "
                               "dual {:.2e}, gap {:.2e}, solves' backward error {:.1e}\n",
                               it, lambda, hz, primal, dual, rel_gap, worst_backward_error);
    worst_backward_error = 0;
    if (primal <= settings.tolerance and dual <= settings.tolerance
        and rel_gap <= settings.gap_tolerance)
    {
      result.optimal = true;
      break;
    }
    const double mu = gap / N_all;

    // Scaling, P_p = G^-1 W (so H_p^-1 = P P', a Gram matrix: W^2 is never
    // formed, whose small eigenvalues would be lost to cancellation near the
    // optimum), and M = sum w_p^2 B' H^-1 B.
    static constexpr int slot[3] = {0, 1, 3};
    for (std::size_t p = 0; p < N; ++p)
    {
      const soc::Vec sp3{s[3 * p], s[3 * p + 1], s[3 * p + 2]};
      const soc::Vec zp{z[3 * p], z[3 * p + 1], z[3 * p + 2]};
      if (!soc::interior(sp3) or !soc::interior(zp))
      {
        result.message = fmt::format("iterate left the cone at point {} (iteration {})", p, it);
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
        const soc::Vec col = W[p].times(e);  // W e_j
        for (int i = 0; i < 3; ++i)
          P[3 * i + j] = Gi[i][0] * col[0] + Gi[i][1] * col[1] + Gi[i][2] * col[2];
      }
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
        {
          const double v = P[3 * i] * P[3 * j] + P[3 * i + 1] * P[3 * j + 1] + P[3 * i + 2] * P[3 * j + 2];
          tangent[16 * p + 4 * slot[i] + slot[j]] = _weights[p] * v;
        }
    }
    if (!result.message.empty())
      break;
    write_point_values(tangent, 16, npts, _vinv, *_body.tangent, cells);
    {
      Mat A = w.M->mat();
      MatZeroEntries(A);
      df::assemble_matrix(dl::la::petsc::Matrix::set_block_fn(A, ADD_VALUES), *_body.stiffness,
                          _body.supports);
      MatAssemblyBegin(A, MAT_FLUSH_ASSEMBLY);
      MatAssemblyEnd(A, MAT_FLUSH_ASSEMBLY);
      df::set_diagonal<T>(dl::la::petsc::Matrix::set_fn(A, INSERT_VALUES), *_body.V,
                          _body.supports);
      MatAssemblyBegin(A, MAT_FINAL_ASSEMBLY);
      MatAssemblyEnd(A, MAT_FINAL_ASSEMBLY);
    }
    KSPSetOperators(ksp, w.M->mat(), w.M->mat());
    solve_M(w.f, w.Mf);
    const double fMf = dl::la::inner_product(w.f, w.Mf);

    // The Newton system
    //   A' dy + G' dz = bx (sigma rows; lambda row: -f' dy = bl),
    //   A dx = by,  G dsigma - W^2 dz = bz,
    // by elimination, in the scaled unknowns: with bz^ = W^-1 bz and
    // d^ = P' (bx - A' dy) (= W dz),
    //   M dy + f dlambda = A P (P' bx + bz^) - by,  -f' dy = bl,
    //   dsigma = P (d^ + bz^),  dz = W^-1 d^.
    // Then refined on the full system.
    double dlambda = 0;
    struct Direction
    {
      std::vector<double> sig, z, zhat;  // zhat = W dz
      double lambda = 0;
    };
    auto P_times = [&](std::size_t p, const double* x, bool transpose)
    {
      const double* P = &Pm[9 * p];
      soc::Vec y{};
      for (int i = 0; i < 3; ++i)
        y[i] = transpose ? P[i] * x[0] + P[3 + i] * x[1] + P[6 + i] * x[2]
                         : P[3 * i] * x[0] + P[3 * i + 1] * x[1] + P[3 * i + 2] * x[2];
      return y;
    };
    std::vector<double> bz_hat(3 * N);
    auto kkt_solve = [&](const std::vector<double>& bx, double bl, const dl::la::Vector<T>& by,
                         const std::vector<double>& bz, Direction& d, dl::la::Vector<T>& dy)
    {
      d.sig.resize(3 * N);
      d.z.resize(3 * N);
      d.zhat.resize(3 * N);
      for (std::size_t p = 0; p < N; ++p)
      {
        const soc::Vec bh = W[p].times({bz[3 * p], bz[3 * p + 1], bz[3 * p + 2]}, true);
        const soc::Vec t = P_times(p, &bx[3 * p], true);
        const soc::Vec u{t[0] + bh[0], t[1] + bh[1], t[2] + bh[2]};
        const soc::Vec Pu = P_times(p, u.data(), false);
        for (int i = 0; i < 3; ++i)
        {
          bz_hat[3 * p + i] = bh[i];
          Asig_tmp[3 * p + i] = Pu[i];
        }
      }
      internal_force(Asig_tmp, w.q);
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
    };
    Direction d, c;
    std::vector<double> Rx(3 * N), Rz(3 * N), zhat(3 * N);
    auto newton = [&](const std::vector<double>& bz)
    {
      for (std::size_t i = 0; i < 3 * N; ++i)
        Rx[i] = -r_d[i];
      kkt_solve(Rx, -rd_lambda, w.r_p_negated(), bz, d, w.dy);
      for (int refinement = 0; refinement < kKktRefinements; ++refinement)
      {
        // Residuals of the full system at (d, dy).
        strain(w.dy, e_dy);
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
        const double Rl = -rd_lambda + dl::la::inner_product(w.f, w.dy);
        internal_force(d.sig, w.Ry);
        {
          auto ry = w.Ry.mutable_array();
          auto rp = w.r_p.array();
          auto fa = w.f.array();
          for (std::size_t i = 0; i < ry.size(); ++i)
            ry[i] = -rp[i] - (ry[i] - d.lambda * fa[i]);
        }
        kkt_solve(Rx, Rl, w.Ry, Rz, c, w.ddy);
        for (std::size_t i = 0; i < 3 * N; ++i)
        {
          d.sig[i] += c.sig[i];
          d.z[i] += c.z[i];
          d.zhat[i] += c.zhat[i];
        }
        d.lambda += c.lambda;
        auto da = w.dy.mutable_array();
        auto dd = w.ddy.array();
        for (std::size_t i = 0; i < da.size(); ++i)
          da[i] += dd[i];
        w.dy.scatter_fwd();
      }
      dsig = d.sig;
      dz = d.z;
      zhat = d.zhat;
      dlambda = d.lambda;
    };
    // Longest step in the cone for both s and z, all ranks.
    auto step_length = [&](const std::vector<double>& a, const std::vector<double>& da,
                           const std::vector<double>& b, const std::vector<double>& db)
    {
      double alpha = std::numeric_limits<double>::infinity();
      for (std::size_t p = 0; p < N; ++p)
      {
        alpha = std::min(alpha, soc::max_step({a[3 * p], a[3 * p + 1], a[3 * p + 2]},
                                              {da[3 * p], da[3 * p + 1], da[3 * p + 2]}));
        alpha = std::min(alpha, soc::max_step({b[3 * p], b[3 * p + 1], b[3 * p + 2]},
                                              {db[3 * p], db[3 * p + 1], db[3 * p + 2]}));
      }
      return min_over_ranks(comm, alpha);
    };

    // Predictor (affine scaling): r_c = -lambda o lambda, so W (lambda \ r_c) = -s:
    // bz = -r_g + s, Delta s = -s - W^2 Delta z = -s - W zhat.
    std::vector<double> bz(3 * N);
    for (std::size_t i = 0; i < 3 * N; ++i)
      bz[i] = -r_g[i] + s[i];
    newton(bz);
    for (std::size_t p = 0; p < N; ++p)
    {
      const soc::Vec v = W[p].times({zhat[3 * p], zhat[3 * p + 1], zhat[3 * p + 2]});
      for (int i = 0; i < 3; ++i)
      {
        ds_a[3 * p + i] = -s[3 * p + i] - v[i];
        dz_a[3 * p + i] = dz[3 * p + i];
      }
    }
    const double alpha_a = std::min(1.0, step_length(s, ds_a, z, dz_a));
    double gap_a = 0;
    for (std::size_t i = 0; i < 3 * N; ++i)
      gap_a += (s[i] + alpha_a * ds_a[i]) * (z[i] + alpha_a * dz_a[i]);
    gap_a = sum_over_ranks(comm, gap_a);
    const double sigma_c = std::pow(std::clamp(gap_a / gap, 0.0, 1.0), 3);

    // Corrector: r_c = sigma mu e - lambda o lambda - (W^-1 ds_a) o (W dz_a);
    // bz = -r_g - W (lambda \ r_c), Delta s = W (lambda \ r_c - W Delta z).
    std::vector<soc::Vec> lrc(N);
    for (std::size_t p = 0; p < N; ++p)
    {
      const soc::Vec a = W[p].times({ds_a[3 * p], ds_a[3 * p + 1], ds_a[3 * p + 2]}, true);
      const soc::Vec b = W[p].times({dz_a[3 * p], dz_a[3 * p + 1], dz_a[3 * p + 2]});
      const soc::Vec ab = soc::product(a, b), ll = soc::product(lam[p], lam[p]);
      const soc::Vec rc{sigma_c * mu - ll[0] - ab[0], -ll[1] - ab[1], -ll[2] - ab[2]};
      lrc[p] = soc::inverse_product(lam[p], rc);
      const soc::Vec Wl = W[p].times(lrc[p]);
      for (int i = 0; i < 3; ++i)
        bz[3 * p + i] = -r_g[3 * p + i] - Wl[i];
    }
    newton(bz);
    for (std::size_t p = 0; p < N; ++p)
    {
      const soc::Vec v = W[p].times({lrc[p][0] - zhat[3 * p], lrc[p][1] - zhat[3 * p + 1],
                                     lrc[p][2] - zhat[3 * p + 2]});
      for (int i = 0; i < 3; ++i)
        ds[3 * p + i] = v[i];
    }
    const double alpha = std::min(1.0, 0.99 * step_length(s, ds, z, dz));
    for (std::size_t i = 0; i < 3 * N; ++i)
    {
      sig[i] += alpha * dsig[i];
      s[i] += alpha * ds[i];
      z[i] += alpha * dz[i];
    }
    lambda += alpha * dlambda;
    {
      auto ya = w.y.mutable_array();
      auto dd = w.dy.array();
      for (std::size_t i = 0; i < ya.size(); ++i)
        ya[i] += alpha * dd[i];
    }
    w.y.scatter_fwd();
    result.iterations = it + 1;
  }
  if (!result.optimal and result.message.empty())
    result.message = fmt::format("not optimal after {} interior-point iterations",
                                 result.iterations);
  // The mechanism: v = -y, so that f(v) = 1 (the weight does work on it).
  {
    auto m = _mechanism->x()->mutable_array();
    auto ya = w.y.array();
    for (std::size_t i = 0; i < m.size(); ++i)
      m[i] = -ya[i];
    _mechanism->x()->scatter_fwd();
  }
  result.seconds
      = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

StrengthReductionResult StaticLimit::factor_of_safety(double tol,
                                                      const ConeProgramSettings& settings)
{
  StrengthReductionResult r;
  const auto start = std::chrono::steady_clock::now();
  auto lambda_at = [&](double F)
  {
    const ConeProgramResult c = load_factor(F, settings);
    ++r.programs;
    r.iterations += c.iterations;
    if (!c.optimal)
      throw std::runtime_error(fmt::format("the static limit at F = {:.5f}: {}", F, c.message));
    r.history.emplace_back(F, c.lambda);
    return c.lambda;
  };
  // lambda falls with F; log lambda against log F is nearly linear.
  double F0 = 1, l0 = lambda_at(F0);
  double F1 = F0 * std::pow(l0, 0.7), l1 = lambda_at(F1);
  for (int i = 0; i < 12 and !(std::abs(l1 - 1) < tol); ++i)
  {
    const double slope = (std::log(l1) - std::log(l0)) / (std::log(F1) - std::log(F0));
    const double F2 = std::exp(std::log(F1) - std::log(l1) / slope);
    F0 = F1;
    l0 = l1;
    F1 = F2;
    l1 = lambda_at(F1);
  }
  r.F = F1;
  r.converged = std::abs(l1 - 1) < tol;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

} // namespace hopper::plasticity
