#include "plasticity/plastic_problem.h"
#include "mpi_reductions.h"
#include "errors.h"
#include "plasticity.h"

#include <dolfinx/fem/assembler.h>
#include <dolfinx/fem/petsc.h>
#include <dolfinx/fem/utils.h>
#include <dolfinx/la/utils.h>
#include <petscmat.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <stdexcept>

namespace hopper::plasticity
{
namespace df = dolfinx::fem;
namespace dl = dolfinx;

namespace
{

void mark_modified(Vec v)
{
  PetscScalar* a;
  VecGetArray(v, &a);
  VecRestoreArray(v, &a);
}

std::unique_ptr<dl::la::petsc::Matrix> create_matrix(const df::Form<T>& a)
{
  dl::la::SparsityPattern pattern = df::create_sparsity_pattern(a);
  pattern.assemble();
  return std::make_unique<dl::la::petsc::Matrix>(
      dl::la::petsc::create_matrix(a.mesh()->comm(), pattern, "aij"), false);
}
/// A failed linear solve in the step's report: singular, or another failure.
void record(StepReport& rep, const LinearSolveError& e)
{
  rep.message = e.what();
  rep.singular = e.singular_factorisation;
  rep.linear_solver_failed = !e.singular_factorisation;
  rep.ill_conditioned = std::isfinite(e.relative_residual);
}
} // namespace

PlasticProblem::PlasticProblem(
    std::shared_ptr<dl::mesh::Mesh> mesh, int degree, const Elastic& elastic,
    const MohrCoulomb& material,
    std::shared_ptr<const dl::mesh::MeshTags<std::int32_t>> load_facets)
    : _mesh(mesh), _load_facets(load_facets), _degree(degree),
      _el(elastic), _mc(material)
{
  if (degree != 1 and degree != 2)
    throw std::invalid_argument("PlasticProblem: degree must be 1 or 2");
  _el.validate();
  _mc.validate();
  const bool p1 = degree == 1;
  auto space = p1 ? functionspace_form_plasticity_F_p1 : functionspace_form_plasticity_F_p2;
  auto space_J = p1 ? functionspace_form_plasticity_J_p1 : functionspace_form_plasticity_J_p2;
  const std::string k = p1 ? "_p1" : "_p2";
  _V = std::make_shared<df::FunctionSpace>(
      df::create_functionspace(space, "v_0", _mesh));
  _S = std::make_shared<df::FunctionSpace>(df::create_functionspace(space, "stress" + k, _mesh));
  _C = std::make_shared<df::FunctionSpace>(
      df::create_functionspace(space_J, "tangent" + k, _mesh));
  _u = std::make_shared<df::Function<T>>(_V);
  _u->name = "displacement";
  _u_n = std::make_shared<df::Function<T>>(_V);
  _stress = std::make_shared<df::Function<T>>(_S);
  _tangent = std::make_shared<df::Function<T>>(_C);

  _gamma = std::make_shared<df::Constant<T>>(0.0);
  _pressure = std::make_shared<df::Constant<T>>(0.0);
  _E = std::make_shared<df::Constant<T>>(_el.E);
  _nu = std::make_shared<df::Constant<T>>(_el.nu);
  const std::map<std::string, std::shared_ptr<const df::Function<T>>> coeffs
      = {{"u" + k, _u}, {"stress" + k, _stress}, {"tangent" + k, _tangent}};
  const std::map<std::string, std::shared_ptr<const df::Constant<T>>> constants
      = {{"gamma_w", _gamma}, {"pressure", _pressure}, {"E", _E}, {"nu", _nu}};
  std::map<df::IntegralType, const dl::mesh::MeshTags<int>*> subdomains;
  if (_load_facets)
    subdomains[df::IntegralType::exterior_facet] = _load_facets.get();
  auto make = [&](ufcx_form* form)
  {
    std::vector<std::shared_ptr<const df::FunctionSpace>> spaces(form->rank, _V);
    return std::make_shared<df::Form<T>>(
        df::create_form<T>(*form, spaces, coeffs, constants, subdomains, _mesh));
  };
  _F = make(p1 ? form_plasticity_F_p1 : form_plasticity_F_p2);
  _J = make(p1 ? form_plasticity_J_p1 : form_plasticity_J_p2);
  _Fext = make(p1 ? form_plasticity_Fext_p1 : form_plasticity_Fext_p2);
  _Jel = make(p1 ? form_plasticity_Jel_p1 : form_plasticity_Jel_p2);
  // Material points: those of the strain expression, which
  // forms/plasticity.py takes from the rule the P2 forms are integrated with.
  _points = std::make_unique<MaterialPoints>(
      std::make_unique<df::Expression<T>>(df::create_expression<T>(
          *(p1 ? expression_plasticity_strain_p1 : expression_plasticity_strain_p2),
          {{"u" + k, _u}}, {}, _mesh)),
      _stress, _tangent);
  _points->set_uniform(_el, _mc);

  _b = std::make_unique<dl::la::Vector<T>>(_V->dofmap()->index_map, _V->dofmap()->index_map_bs());
  _du = std::make_unique<dl::la::Vector<T>>(_V->dofmap()->index_map, _V->dofmap()->index_map_bs());
  _b_petsc = dl::la::petsc::create_vector_wrap(*_b);
  _du_petsc = dl::la::petsc::create_vector_wrap(*_du);
  _A = create_matrix(*_J);
}

PlasticProblem::~PlasticProblem()
{
  VecDestroy(&_b_petsc);
  VecDestroy(&_du_petsc);
}

void PlasticProblem::set_bcs(BCs bcs) { _bcs = std::move(bcs); }
void PlasticProblem::set_unit_weight(double gamma) { _gamma->value[0] = gamma; }
void PlasticProblem::set_pressure(double p) { _pressure->value[0] = p; }
void PlasticProblem::set_material(const MohrCoulomb& mc)
{
  mc.validate();
  _mc = mc;
  _points->set_uniform(_el, _mc);
}

double PlasticProblem::reaction_norm()
{
  // _b holds the raw residual (before BC rows).
  auto b = _b->array();
  const std::int32_t owned = _V->dofmap()->index_map->size_local() * _V->dofmap()->index_map_bs();
  double s = 0;
  for (const auto& bc : _bcs)
  {
    const auto [dofs, n_owned] = bc->dof_indices();
    for (std::int32_t d : dofs)
      if (d < owned)
        s += b[d] * b[d];
  }
  return std::sqrt(sum_over_ranks(_mesh->comm(), s));
}

double PlasticProblem::assemble_residual()
{
  std::fill(_b->mutable_array().begin(), _b->mutable_array().end(), 0.0);
  df::assemble_vector<T>(_b->mutable_array(), *_F);
  _b->scatter_rev(std::plus<T>());
  df::set_bc<T>(_b->mutable_array(), _bcs, _u->x()->array(), -1.0);
  mark_modified(_b_petsc);
  return dl::la::norm(*_b);
}

void PlasticProblem::assemble_jacobian(const df::Form<T>& J)
{
  Mat A = _A->mat();
  MatZeroEntries(A);
  df::assemble_matrix(dl::la::petsc::Matrix::set_block_fn(A, ADD_VALUES), J, _bcs);
  MatAssemblyBegin(A, MAT_FLUSH_ASSEMBLY);
  MatAssemblyEnd(A, MAT_FLUSH_ASSEMBLY);
  df::set_diagonal<T>(dl::la::petsc::Matrix::set_fn(A, INSERT_VALUES), *_V, _bcs);
  MatAssemblyBegin(A, MAT_FINAL_ASSEMBLY);
  MatAssemblyEnd(A, MAT_FINAL_ASSEMBLY);
}

StepReport PlasticProblem::solve(LinearSolver& solver, const StepSettings& settings)
{
  StepReport rep;
  MPI_Comm comm = _mesh->comm();
  auto& u = *_u->x();
  const int npts = _points->points_per_cell();
  const double np_global = sum_over_ranks(comm, static_cast<double>(
      _mesh->topology().index_map(2)->size_local() * npts));

  // Load scale: the external load on the free dofs.
  std::fill(_b->mutable_array().begin(), _b->mutable_array().end(), 0.0);
  df::assemble_vector<T>(_b->mutable_array(), *_Fext);
  _b->scatter_rev(std::plus<T>());
  df::set_bc<T>(_b->mutable_array(), _bcs, 0.0);
  const double fext = dl::la::norm(*_b);

  // Mechanism indicators of the current iterate.
  std::size_t plastic = 0;
  auto indicators = [&]
  {
    const std::int32_t owned = _mesh->topology().index_map(2)->size_local() * npts;
    std::size_t n = 0;
    for (std::int32_t p = 0; p < owned; ++p)
      n += _points->plastic()[p];
    rep.plastic_fraction = sum_over_ranks(comm, static_cast<double>(n)) / np_global;
    double m = 0;
    auto a = u.array();
    auto a0 = _u_n->x()->array();
    for (std::size_t i = 0; i < a.size(); ++i)
      m = std::max(m, std::abs(a[i] - a0[i]));
    rep.max_increment = max_over_ranks(comm, m);
  };

  // Residual at u (the state follows u); sets rep.reference.
  auto residual = [&]() -> double
  {
    u.scatter_fwd();
    try
    {
      plastic = _points->update_all();
    }
    catch (const std::invalid_argument&)
    {
      return NAN; // non-finite trial stress
    }
    std::fill(_b->mutable_array().begin(), _b->mutable_array().end(), 0.0);
    df::assemble_vector<T>(_b->mutable_array(), *_F);
    _b->scatter_rev(std::plus<T>());
    const double reactions = reaction_norm();
    rep.reference = std::max({fext, reactions, 1e-300});
    df::set_bc<T>(_b->mutable_array(), _bcs, u.array(), -1.0);
    mark_modified(_b_petsc);
    return dl::la::norm(*_b);
  };

  // Prescribed displacements that changed since u_n: a first Newton step
  // from u_n with the increment imposed through the tangent (lifting), so
  // the prescribed motion spreads into the body instead of being a jump of
  // the boundary nodes alone. Without such increments u starts at u_n.
  std::vector<T> g(u.array().begin(), u.array().end());
  df::set_bc<T>(std::span<T>(g), _bcs);
  double moved = 0;
  for (std::size_t i = 0; i < g.size(); ++i)
    moved = std::max(moved, std::abs(g[i] - u.array()[i]));
  moved = max_over_ranks(comm, moved);
  double norm = residual();
  if (moved > 0 and std::isfinite(norm))
  {
    rep.residuals.push_back(norm / rep.reference);
    assemble_jacobian(*_J);
    std::fill(_b->mutable_array().begin(), _b->mutable_array().end(), 0.0);
    df::assemble_vector<T>(_b->mutable_array(), *_F);
    // b_f += J_fb (g - u_n)_b; rows of constrained dofs: u_n - g.
    df::apply_lifting<T>(_b->mutable_array(), {_J}, {_bcs}, {u.array()}, -1.0);
    _b->scatter_rev(std::plus<T>());
    df::set_bc<T>(_b->mutable_array(), _bcs, u.array(), -1.0);
    mark_modified(_b_petsc);
    try
    {
      solver.solve(_A->mat(), _du_petsc, _b_petsc);
    }
    catch (const LinearSolveError& e)
    {
      record(rep, e);
      indicators();
      return rep;
    }
    ++rep.iterations;
    _du->scatter_fwd();
    auto ua = u.mutable_array();
    auto du = _du->array();
    for (std::size_t i = 0; i < ua.size(); ++i)
      ua[i] -= du[i];
    df::set_bc<T>(u.mutable_array(), _bcs); // exactly g (round-off)
    norm = residual();
  }
  auto finish = [&](StepReport& r) -> StepReport
  {
    indicators();
    if (settings.verbose)
    {
      std::cout << "\n    regions:";
      std::vector<int> hist(12, 0);
      for (auto g : _points->region())
        ++hist[g];
      for (int i = 0; i < 12; ++i)
        if (hist[i])
          std::cout << " " << to_string(static_cast<Region>(i)) << "=" << hist[i];
      std::cout << (r.converged ? "  converged" : "  NOT converged: " + r.message)
                << "  (plastic " << r.plastic_fraction << ")\n";
    }
    return r;
  };
  std::vector<signed char> region_prev = _points->region();
  std::vector<char> plastic_prev = _points->plastic();
  std::vector<int> flips(plastic_prev.size(), 0);
  const Mat4 Ce = elastic_matrix(_el);
  std::vector<double> ctan_used;
  const int chatter_flips = settings.chatter_flips;
  while (true)
  {
    bool blended_now = false;
    if (settings.verbose)
      std::cout << " " << norm / rep.reference;
    rep.residuals.push_back(norm / rep.reference);
    if (!std::isfinite(norm))
    {
      rep.non_finite = true;
      rep.message = "residual not finite";
      return finish(rep);
    }
    if (norm <= settings.rtol * rep.reference)
    {
      rep.converged = true;
      return finish(rep);
    }
    if (rep.iterations >= settings.max_iterations)
    {
      rep.message = "no convergence in " + std::to_string(settings.max_iterations)
                    + " Newton iterations";
      return finish(rep);
    }
    // The tangent: consistent, but elastic at chattering points.
    ctan_used = _points->tangent();
    if (chatter_flips > 0)
    {
      int n = 0;
      for (std::size_t p = 0; p < flips.size(); ++p)
        if (flips[p] >= chatter_flips)
        {
          ++n;
          for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j)
              ctan_used[16 * p + 4 * i + j] = Ce[i][j];
        }
      rep.chattering_points = std::max(rep.chattering_points, n);
      if (n > 0)
        _points->write_tangent(ctan_used);
    }
    assemble_jacobian(*_J);
    try
    {
      solver.solve(_A->mat(), _du_petsc, _b_petsc);
    }
    catch (const LinearSolveError& e)
    {
      // A singular or ill-conditioned consistent tangent (perfect
      // plasticity: each yielding point's tangent is rank deficient; a node
      // held only by yielding cells has no stiffness). Retry this iteration
      // once with the tangent blended with the elastic one,
      // (1 - beta) C_t + beta C_el, beta = kTangentBlend: a modified Newton
      // direction (convergence then linear at rate ~beta).
      if (!std::isfinite(e.relative_residual))
      {
        rep.message = e.what();
        rep.linear_solver_failed = true;
        return finish(rep);
      }
      ++rep.blended_iterations;
      blended_now = true;
      std::vector<double> blended(ctan_used);
      for (std::size_t p = 0; p < blended.size() / 16; ++p)
        for (int i = 0; i < 4; ++i)
          for (int j = 0; j < 4; ++j)
            blended[16 * p + 4 * i + j]
                = (1 - kTangentBlend) * ctan_used[16 * p + 4 * i + j] + kTangentBlend * Ce[i][j];
      _points->write_tangent(blended);
      assemble_jacobian(*_J);
      try
      {
        solver.solve(_A->mat(), _du_petsc, _b_petsc);
      }
      catch (const LinearSolveError& e2)
      {
        record(rep, e2);
        return finish(rep);
      }
    }
    ++rep.iterations;
    _du->scatter_fwd();

    const std::vector<double> u0(u.array().begin(), u.array().end());
    auto step = [&](double alpha)
    {
      auto ua = u.mutable_array();
      auto du = _du->array();
      for (std::size_t i = 0; i < ua.size(); ++i)
        ua[i] = u0[i] - alpha * du[i];
      return residual();
    };
    double best_alpha = NAN, best = NAN;
    if (settings.line_search == LineSearch::directional)
    {
      // g(alpha) = du . R(u0 - alpha du); _b holds R(u0), just solved for.
      auto slope = [&]
      {
        double g = 0;
        VecDot(_du_petsc, _b_petsc, &g);
        return g;
      };
      const LineSearchStep ls = directional_line_search(
          slope(),
          [&](double alpha)
          {
            const double r = step(alpha);
            return std::pair{r, std::isfinite(r) ? slope() : NAN};
          },
          settings.max_backtracks);
      best_alpha = ls.alpha;
      best = ls.norm;
    }
    if (!std::isfinite(best_alpha))
    {
      // Backtracking on ||R||: the first step that decreases it enough,
      // else the best one tried.
      double alpha = 1.0, trial = NAN;
      best = INFINITY;
      for (int k = 0; k <= settings.max_backtracks; ++k, alpha *= 0.5)
      {
        trial = step(alpha);
        if (trial < best)
        {
          best = trial;
          best_alpha = alpha;
        }
        if (trial < (1.0 - 1e-4 * alpha) * norm)
          break;
      }
      if (!(trial == best and alpha == best_alpha))
        best = step(best_alpha);
    }
    norm = best;
    for (std::size_t p = 0; p < flips.size(); ++p)
      flips[p] += _points->plastic()[p] != plastic_prev[p];
    plastic_prev = _points->plastic();
    if (settings.verbose)
    {
      std::size_t sw = 0;
      for (std::size_t p = 0; p < region_prev.size(); ++p)
        sw += _points->region()[p] != region_prev[p];
      std::cout << " [a=" << best_alpha << " sw=" << sw << (blended_now ? " B" : "")
                << " chat=" << rep.chattering_points;
      std::cout << "]";
      region_prev = _points->region();
    }
  }
}

void PlasticProblem::commit()
{
  std::copy(_u->x()->array().begin(), _u->x()->array().end(),
            _u_n->x()->mutable_array().begin());
  _points->commit();
}

double PlasticProblem::max_displacement() const
{
  double m = 0;
  for (double v : _u->x()->array())
    m = std::max(m, std::abs(v));
  return max_over_ranks(_mesh->comm(), m);
}

void PlasticProblem::rollback()
{
  std::copy(_u_n->x()->array().begin(), _u_n->x()->array().end(),
            _u->x()->mutable_array().begin());
}

double PlasticProblem::reaction(const std::vector<std::int32_t>& dofs)
{
  std::fill(_b->mutable_array().begin(), _b->mutable_array().end(), 0.0);
  _u->x()->scatter_fwd();
  _points->update_all();
  df::assemble_vector<T>(_b->mutable_array(), *_F);
  _b->scatter_rev(std::plus<T>());
  const std::int32_t owned = _V->dofmap()->index_map->size_local() * _V->dofmap()->index_map_bs();
  double s = 0;
  auto b = _b->array();
  for (std::int32_t d : dofs)
    if (d < owned)
      s += b[d];
  return sum_over_ranks(_mesh->comm(), s);
}

std::shared_ptr<df::Function<T>> PlasticProblem::solve_elastic(LinearSolver& solver)
{
  auto uel = std::make_shared<df::Function<T>>(_V);
  auto A = create_matrix(*_Jel);
  Mat M = A->mat();
  df::assemble_matrix(dl::la::petsc::Matrix::set_block_fn(M, ADD_VALUES), *_Jel, _bcs);
  MatAssemblyBegin(M, MAT_FLUSH_ASSEMBLY);
  MatAssemblyEnd(M, MAT_FLUSH_ASSEMBLY);
  df::set_diagonal<T>(dl::la::petsc::Matrix::set_fn(M, INSERT_VALUES), *_V, _bcs);
  MatAssemblyBegin(M, MAT_FINAL_ASSEMBLY);
  MatAssemblyEnd(M, MAT_FINAL_ASSEMBLY);
  dl::la::Vector<T> b(_V->dofmap()->index_map, _V->dofmap()->index_map_bs());
  df::assemble_vector<T>(b.mutable_array(), *_Fext);
  df::apply_lifting<T>(b.mutable_array(), {_Jel}, {_bcs}, {}, 1.0);
  b.scatter_rev(std::plus<T>());
  df::set_bc<T>(b.mutable_array(), _bcs);
  Vec bp = dl::la::petsc::create_vector_wrap(b);
  Vec xp = dl::la::petsc::create_vector_wrap(*uel->x());
  solver.solve(M, xp, bp);
  VecDestroy(&bp);
  VecDestroy(&xp);
  uel->x()->scatter_fwd();
  return uel;
}

double PlasticProblem::plastic_fraction_total() const
{
  const std::int32_t owned
      = _mesh->topology().index_map(2)->size_local() * _points->points_per_cell();
  const std::vector<double>& ep = _points->plastic_strain();
  double n = 0;
  for (std::int32_t p = 0; p < owned; ++p)
  {
    double s = 0;
    for (int i = 0; i < 4; ++i)
      s += std::abs(ep[4 * p + i]);
    n += s > 0;
  }
  MPI_Comm comm = _mesh->comm();
  return sum_over_ranks(comm, n) / sum_over_ranks(comm, owned);
}

double PlasticProblem::max_yield_excess() const
{
  double m = -INFINITY;
  const std::vector<double>& sn = _points->committed_stress();
  const std::size_t np = sn.size() / 4;
  for (std::size_t p = 0; p < np; ++p)
  {
    const Vec4 s{sn[4 * p], sn[4 * p + 1], sn[4 * p + 2], sn[4 * p + 3]};
    const YieldValues y = yield_values(s, _mc);
    m = std::max({m, y.mohr_coulomb, y.tension});
  }
  return max_over_ranks(_mesh->comm(), m) / std::max(_mc.c, 1.0);
}


} // namespace hopper::plasticity
