// The static limit's body and its searches in F: the strength reduction
// (the secant on lambda(F) = 1) and the non-dilating wall's fixed point.
// One cone program, the interior point itself, is cone_program.cpp.
#include "plasticity/static_limit.h"
#include "mpi_reductions.h"
#include "errors.h"
#include "plasticity.h"
#include "plasticity/cone_program.h"
#include "plasticity/material_points.h"
#include "plasticity/plastic_problem.h"

#include <dolfinx/fem/assembler.h>
#include <dolfinx/fem/utils.h>
#include <dolfinx/mesh/Mesh.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <numeric>
#include <stdexcept>

namespace hopper::plasticity
{
namespace
{
/// The non-dilating wall's fixed point moves t_n this fraction of the way
/// to the last solution's. Case 1, M1, each step's secant converged: F
/// from the associated wall's 0.8152 goes 0.8065, 0.8177, 0.8129, 0.8131
/// undamped, 0.8094, 0.8146, 0.8148 with 0.7. Carried on, both wander in
/// [0.8133, 0.8148]: t_n is not unique where the wall does not slip, so F
/// is a fixed point to about 0.2 %, not to the secant's 1e-4 (and to 2 %
/// with filling consolidation, whose mechanism slides along the wall).
constexpr double kWallRelaxation = 0.7;
/// Programs of the fixed point before it may stop: its first t_n is the
/// associated wall's, which the first two steps move most.
constexpr int kWallMinSteps = 3;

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

} // namespace

std::vector<std::pair<std::string, std::string>> static_limit_solver_options()
{
  return {{"ksp_type", "preonly"}, {"pc_type", "cholesky"}, {"pc_factor_mat_solver_type", "mumps"},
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
  b.cells.resize(mesh->topology().index_map(2)->size_local());
  std::iota(b.cells.begin(), b.cells.end(), 0);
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
StaticLimit::StaticLimit(DiscreteBody body, std::vector<double> cohesion,
                         std::vector<double> phi, double stress_scale, LinearSolver& solver)
    : _body(std::move(body)), _cohesion(std::move(cohesion)), _phi(std::move(phi)),
      _S(stress_scale), _solver(solver)
{
  auto mesh = _body.V->mesh();
  auto cell_map = mesh->topology().index_map(2);
  _local_cells = cell_map->size_local() + cell_map->num_ghosts();
  for (std::int32_t c : _body.cells)
  {
    if (c < 0 or c >= cell_map->size_local())
      throw std::invalid_argument("StaticLimit: the body's cells must be owned local cells");
    if (c >= std::int32_t(_cohesion.size()) or c >= std::int32_t(_phi.size()))
      throw std::invalid_argument("StaticLimit: cohesion and phi are needed for every cell");
    if (!(_phi[c] > 0 and _phi[c] < M_PI / 2) or !(_cohesion[c] >= 0))
      throw std::invalid_argument(fmt::format(
          "StaticLimit: cell {}: phi = {} rad, c = {} Pa: the cone program needs "
          "0 < phi < pi/2 and c >= 0",
          c, _phi[c], _cohesion[c]));
  }
  if (!(_S >= 0))
    throw std::invalid_argument("StaticLimit: the stress scale must not be negative");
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
  const std::vector<double> det = jacobian_determinants(*mesh, cell_map->size_local());
  for (std::int32_t c : _body.cells)
    for (int q = 0; q < _npts; ++q)
      _weights.push_back(wq[q] * det[c]);
  for (const auto& bc : _body.supports)
  {
    const auto [dofs, n_owned] = bc->dof_indices();
    _support_dofs.insert(_support_dofs.end(), dofs.begin(), dofs.end());
  }

  // Wall points: three Gauss points per facet (Gauss-Legendre on [0, 1]).
  if (!_body.wall_facets.empty())
  {
    if (_body.V->element()->space_dimension() != 12)
      throw std::invalid_argument("StaticLimit: wall tractions need the P2 vector space");
    const bool friction = _body.wall_friction > 0 or _body.wall_adhesion > 0;
    _wall_vars = friction ? 2 : 1;
    _wall_cones = friction ? 3 : 1;
    const auto& topology = mesh->topology();
    auto f_to_c = topology.connectivity(1, 2);
    auto f_to_v = topology.connectivity(1, 0);
    auto c_to_v = topology.connectivity(2, 0);
    if (!f_to_c or !f_to_v or !c_to_v)
      throw std::runtime_error("StaticLimit: the mesh's facet connectivity is missing");
    auto x = mesh->geometry().x();
    const auto& xdofs = mesh->geometry().dofmap();
    const double g = std::sqrt(3.0 / 5.0);
    const std::array<double, 3> gs{0.5 - 0.5 * g, 0.5, 0.5 + 0.5 * g}, gw{5.0 / 18, 8.0 / 18, 5.0 / 18};
    for (std::int32_t f : _body.wall_facets)
    {
      const std::int32_t c = f_to_c->links(f)[0];
      auto cv = c_to_v->links(c);
      auto fv = f_to_v->links(f);
      int lf = 0;  // the local facet: opposite the vertex not on it
      while (lf < 3 and (cv[lf] == fv[0] or cv[lf] == fv[1]))
        ++lf;
      if (lf == 3 or fv.size() != 2)
        throw std::runtime_error("StaticLimit: a wall facet is not a facet of its cell");
      const int ia = (lf + 1) % 3, ib = (lf + 2) % 3;
      auto cd = _body.V->dofmap()->cell_dofs(c);
      auto nodes = xdofs.links(c);
      const double* pa = &x[3 * nodes[ia]];
      const double* pb = &x[3 * nodes[ib]];
      const double* po = &x[3 * nodes[lf]];
      const double L = std::hypot(pb[0] - pa[0], pb[1] - pa[1]);
      std::array<double, 2> t{(pb[0] - pa[0]) / L, (pb[1] - pa[1]) / L}, n{t[1], -t[0]};
      if (n[0] * (pa[0] - po[0]) + n[1] * (pa[1] - po[1]) < 0)
        n = {-n[0], -n[1]};  // outward from the powder
      for (int q = 0; q < 3; ++q)
      {
        const double r = gs[q];
        _wall.push_back({{cd[ia], cd[ib], cd[3 + lf]},
                         {(1 - r) * (1 - 2 * r), r * (2 * r - 1), 4 * r * (1 - r)}, n, t,
                         gw[q] * L});
      }
    }
  }
  if (_S == 0)
  {
    // Automatic: the mean unit weight times the body's height (rho g H).
    double weight = 0, ymin = INFINITY, ymax = -INFINITY;
    const std::size_t owned = 2 * std::size_t(_body.V->dofmap()->index_map->size_local());
    for (std::size_t i = 1; i < owned; i += 2)
      weight -= _body.load[i];
    auto x = mesh->geometry().x();
    const auto& xdofs = mesh->geometry().dofmap();
    for (std::int32_t c : _body.cells)
      for (std::int32_t node : xdofs.links(c))
      {
        ymin = std::min(ymin, x[3 * node + 1]);
        ymax = std::max(ymax, x[3 * node + 1]);
      }
    MPI_Comm comm = mesh->comm();
    const double area = sum_over_ranks(comm, std::accumulate(_weights.begin(), _weights.end(), 0.0));
    weight = sum_over_ranks(comm, weight);
    ymax = -min_over_ranks(comm, -ymax);
    ymin = min_over_ranks(comm, ymin);
    _S = std::abs(weight) / area * (ymax - ymin);
    if (!(_S > 0))
      throw std::invalid_argument("StaticLimit: the body carries no load");
  }
  _mechanism = std::make_shared<df::Function<T>>(_body.V);
  _mechanism->name = "collapse mechanism";
  _work = std::make_unique<Workspace>(_body);
}

StaticLimit::~StaticLimit() = default;

double StaticLimit::lambda_at(double& F, const ConeProgramSettings& settings,
                              StrengthReductionResult& r)
{
  // A program starts warm where this object kept an iterate (every program
  // of a secant after the first, and a secant after another on the same
  // body), else cold. A program whose end game fails is solved again from the cold start on a
  // more central path (shorter steps), and then, as the secant needs lambda
  // near the F it asks for, not at it, 1 % further on.
  ConeProgramSettings central = settings;
  central.step_fraction = std::min(settings.step_fraction, 0.9);
  central.max_iterations = 2 * settings.max_iterations;
  central.warm_start = false;
  ConeProgramResult c;
  for (int attempt = 0; attempt < 3; ++attempt)
  {
    if (attempt == 2)
      F *= 1.01;
    ConeProgramSettings first = settings;
    first.warm_start = _warm.valid;
    c = load_factor(F, attempt == 0 ? first : central);
    ++r.programs;
    r.iterations += c.iterations;
    if (c.optimal)
      break;
  }
  if (!c.optimal)
    throw std::runtime_error(fmt::format("the static limit at F = {:.5f}: {}", F, c.message));
  r.history.emplace_back(F, c.lambda);
  return c.lambda;
}

StrengthReductionResult StaticLimit::factor_of_safety(double tol,
                                                      const ConeProgramSettings& settings,
                                                      double F_start)
{
  if (!(F_start > 0))
    throw std::invalid_argument("StaticLimit::factor_of_safety: the first F must be positive");
  StrengthReductionResult r;
  const auto start = std::chrono::steady_clock::now();
  auto done = [&](double F, bool converged)
  {
    r.F = F;
    r.converged = converged;
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return r;
  };
  // lambda falls with F; log lambda against log F is nearly linear.
  double F0 = F_start, l0 = lambda_at(F0, settings, r);
  if (std::abs(l0 - 1) < tol)
    return done(F0, true);
  double F1 = F0 * std::pow(l0, -1 / _slope), l1 = lambda_at(F1, settings, r);
  for (int i = 0; i < 12 and !(std::abs(l1 - 1) < tol); ++i)
  {
    _slope = (std::log(l1) - std::log(l0)) / (std::log(F1) - std::log(F0));
    const double F2 = std::exp(std::log(F1) - std::log(l1) / _slope);
    F0 = F1;
    l0 = l1;
    F1 = F2;
    l1 = lambda_at(F1, settings, r);
  }
  if (F1 != F0 and l1 > 0 and l0 > 0)
    _slope = (std::log(l1) - std::log(l0)) / (std::log(F1) - std::log(F0));
  return done(F1, std::abs(l1 - 1) < tol);
}

StrengthReductionResult StaticLimit::factor_of_safety_non_dilating_wall(
    const ConeProgramSettings& settings, double F_start, double F_tol, int max_programs)
{
  StrengthReductionResult r;
  // Frictionless, or without friction (adhesion alone): the Coulomb cone
  // is then the Tresca wall, and its flow rule the non-dilating one.
  if (_wall_vars < 2 or _body.wall_friction == 0)
    return factor_of_safety(1e-4, settings, F_start);
  const auto start = std::chrono::steady_clock::now();
  const double mu = _body.wall_friction, aw = _body.wall_adhesion;
  std::vector<double> tn = _wall_normal;
  tn.resize(_wall.size(), 0.0);
  // One program per step: the Tresca wall from the last t_n, then F moved
  // along lambda's slope in log-log (the last secant's: the wall's new bound
  // moves lambda too, so a secant through two steps would mix the two).
  double F = F_start;
  // Each program starts cold: the wall's new bound spoils a warm start (case
  // 1, M2: 96-100 iterations instead of 31, from the associated search's
  // iterate; 49 from the fixed point's first). The gap to 1e-4: F is a
  // fixed point to F_tol (114 iterations instead of 127 at 1e-5, F the same
  // to 5e-5).
  ConeProgramSettings cold = settings;
  cold.gap_tolerance = std::max(settings.gap_tolerance, 1e-4);
  try
  {
    for (int k = 0; k < max_programs; ++k)
    {
      _slip_bound.resize(_wall.size());
      for (std::size_t i = 0; i < _wall.size(); ++i)
        _slip_bound[i] = aw + mu * std::max(0.0, -tn[i]);
      _warm.valid = false;
      const double lambda = lambda_at(F, cold, r);
      for (std::size_t i = 0; i < tn.size(); ++i)
        tn[i] += kWallRelaxation * (_wall_normal[i] - tn[i]);
      r.wall_steps = k + 1;
      r.wall_history.push_back(F);
      // Converged where neither the wall's new bound (F against the last
      // step's) nor lambda (F against the next) moves F by more than F_tol.
      const double next = F * std::pow(lambda, -1 / _slope);
      const double last = r.wall_history.size() > 1 ? r.wall_history.end()[-2] : F_start;
      if (k >= kWallMinSteps - 1 and std::abs(next - F) <= F_tol * F
          and std::abs(F - last) <= F_tol * F)
      {
        r.converged = true;
        break;
      }
      F = next;
    }
  }
  catch (...)
  {
    _slip_bound.clear();
    _warm.valid = false;
    throw;
  }
  // The kept iterate is a Tresca wall's: no warm start for the Coulomb
  // cone's programs that may follow.
  _slip_bound.clear();
  _warm.valid = false;
  r.F = F;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

} // namespace hopper::plasticity
