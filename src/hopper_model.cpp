#include "hopper_model.h"
#include "mpi_reductions.h"
#include "plasticity/static_limit.h"
#include "equilibrium.h"
#include "plastic_equilibrium.h"
#include "plasticity.h"
#include "plasticity/material_points.h"
#include "tags.h"

#include <dolfinx/common/Timer.h>
#include <dolfinx/fem/assembler.h>
#include <dolfinx/fem/utils.h>
#include <dolfinx/mesh/utils.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace hopper
{
namespace df = dolfinx::fem;
namespace dm = dolfinx::mesh;

namespace
{
/// The compiled forms of one displacement degree.
struct DegreeForms
{
  ufcx_form* F;
  ufcx_form* J;
  std::array<ufcx_form*, 4> wall_force; // straight x, y; converging x, y
  ufcx_form* wall_pressure;
  ufcx_form* wall_shear;
  ufcx_expression* stress;
  ufcx_function_space* (*space)(const char*);
  const char* u_name;
};

DegreeForms forms_of_degree(int k)
{
  if (k == 1)
    return {form_equilibrium_F_p1,
            form_equilibrium_J_p1,
            {form_equilibrium_wall_straight_fx_p1, form_equilibrium_wall_straight_fy_p1,
             form_equilibrium_wall_converging_fx_p1, form_equilibrium_wall_converging_fy_p1},
            form_equilibrium_wall_pressure_cell_p1,
            form_equilibrium_wall_shear_cell_p1,
            expression_equilibrium_stress_p1,
            functionspace_form_equilibrium_F_p1,
            "u_p1"};
  return {form_equilibrium_F_p2,
          form_equilibrium_J_p2,
          {form_equilibrium_wall_straight_fx_p2, form_equilibrium_wall_straight_fy_p2,
           form_equilibrium_wall_converging_fx_p2, form_equilibrium_wall_converging_fy_p2},
          form_equilibrium_wall_pressure_cell_p2,
          form_equilibrium_wall_shear_cell_p2,
          expression_equilibrium_stress_p2,
          functionspace_form_equilibrium_F_p2,
          "u_p2"};
}

/// The same forms with the stress of the material points
/// (forms/plastic_equilibrium.py); `stress` is unused (the points hold it).
DegreeForms plastic_forms_of_degree(int k)
{
  if (k == 1)
    return {form_plastic_equilibrium_F_p1,
            form_plastic_equilibrium_J_p1,
            {form_plastic_equilibrium_wall_straight_fx_p1,
             form_plastic_equilibrium_wall_straight_fy_p1,
             form_plastic_equilibrium_wall_converging_fx_p1,
             form_plastic_equilibrium_wall_converging_fy_p1},
            form_plastic_equilibrium_wall_pressure_cell_p1,
            form_plastic_equilibrium_wall_shear_cell_p1,
            nullptr,
            functionspace_form_plastic_equilibrium_F_p1,
            "u_p1"};
  return {form_plastic_equilibrium_F_p2,
          form_plastic_equilibrium_J_p2,
          {form_plastic_equilibrium_wall_straight_fx_p2,
           form_plastic_equilibrium_wall_straight_fy_p2,
           form_plastic_equilibrium_wall_converging_fx_p2,
           form_plastic_equilibrium_wall_converging_fy_p2},
          form_plastic_equilibrium_wall_pressure_cell_p2,
          form_plastic_equilibrium_wall_shear_cell_p2,
          nullptr,
          functionspace_form_plastic_equilibrium_F_p2,
          "u_p2"};
}

} // namespace

std::array<double, 2> Reactions::total() const
{
  std::array<double, 2> t;
  for (int k = 0; k < 2; ++k)
    t[k] = gate[k] + symmetry[k] + wall_fixed[k] + wall_straight[k]
           + wall_converging[k];
  return t;
}

double Reactions::vertical_imbalance() const
{
  return std::abs(total()[1] - weight) / weight;
}

HopperModel::~HopperModel() = default;

HopperModel::HopperModel(const HopperMesh& hm, const Case& c)
    : _mesh(hm.mesh), _boundary(hm.boundary), _degree(c.model.degree),
      _walls(c.walls.condition)
{
  const DegreeForms f = forms_of_degree(_degree);
  _V = std::make_shared<df::FunctionSpace>(
      df::create_functionspace(f.space, f.u_name, _mesh));
  _Q = std::make_shared<df::FunctionSpace>(df::create_functionspace(
      functionspace_form_equilibrium_F_p1, "Ex", _mesh));
  _S = std::make_shared<df::FunctionSpace>(df::create_functionspace(
      functionspace_form_equilibrium_pressure_integral, "stress_cell", _mesh));
  auto field = [](std::shared_ptr<const df::FunctionSpace> space, const char* name)
  {
    auto f = std::make_shared<df::Function<T>>(space);
    f->name = name;
    return f;
  };
  auto cell_field = [&](const char* name) { return field(_Q, name); };
  _u = field(_V, "displacement");
  _stress = field(_S, "stress");
  _material = std::make_unique<MaterialState>(_Q);
  _active_flag = cell_field("active");
  _failure = cell_field("failure_indicator");
  _sigma_zz = cell_field("sigma_zz");

  auto constant = [](double v) { return std::make_shared<df::Constant<T>>(v); };
  const bool coulomb = _walls == WallCondition::coulomb;
  _constants = {{"g", constant(c.model.gravity)},
                {"nu", constant(c.material.nu)},
                {"plane_strain", constant(c.model.plane_strain() ? 1.0 : 0.0)},
                {"gamma0", constant(c.walls.gamma0)},
                {"theta", constant(c.walls.theta)},
                // slip: frictionless and bilateral (u.n = 0); coulomb:
                // unilateral contact with the wall yield locus, slipping
                // without dilating or by the associated rule (the wall
                // laws 0, 1, 2 of forms/powder_mechanics.py)
                {"mu", constant(c.walls.mu())},
                {"adhesion", constant(coulomb ? c.walls.adhesion : 0.0)},
                {"wall_law", constant(!coulomb ? 0.0 : c.walls.associated_slip ? 2.0 : 1.0)}};

  if (c.model.plastic())
  {
    const bool p1 = _degree == 1;
    const std::string k = p1 ? "_p1" : "_p2";
    auto F_space = p1 ? functionspace_form_plastic_equilibrium_F_p1
                      : functionspace_form_plastic_equilibrium_F_p2;
    auto J_space = p1 ? functionspace_form_plastic_equilibrium_J_p1
                      : functionspace_form_plastic_equilibrium_J_p2;
    _point_stress = field(std::make_shared<df::FunctionSpace>(
                              df::create_functionspace(F_space, "stress" + k, _mesh)),
                          "point_stress");
    _point_tangent = field(std::make_shared<df::FunctionSpace>(
                               df::create_functionspace(J_space, "tangent" + k, _mesh)),
                           "point_tangent");
    auto strain = std::make_unique<df::Expression<T>>(df::create_expression<T>(
        *(p1 ? expression_plasticity_strain_p1 : expression_plasticity_strain_p2),
        {{"u" + k, _u}}, {}, _mesh));
    _points = std::make_unique<plasticity::MaterialPoints>(std::move(strain), _point_stress,
                                                           _point_tangent);
    _plastic_settings = {c.material.nu, std::atan(c.material.m),
                         c.material.dilatancy_angle * M_PI / 180.0, c.material.tension_cutoff};
    _plastic_strain = cell_field("plastic_strain");
    _yield_flag = cell_field("yielding");
    _multiplier = cell_field("plastic_multiplier");
  }

  _material->set_uniform(c.material.rho0, c.material.E0);
  const std::int32_t num_cells = _mesh->topology().index_map(2)->size_local();
  std::vector<std::int32_t> all(num_cells);
  std::iota(all.begin(), all.end(), 0);
  set_active_cells(all);
}

void HopperModel::set_gate_closed(bool closed)
{
  _gate_closed = closed;
  if (closed)
    _gate_reaction.clear();
  rebuild();
}

void HopperModel::set_gate_support(double fraction)
{
  if (_gate_closed)
  {
    // At a constrained dof the raw residual is the support's force.
    const auto& r = _problem->raw_residual().array();
    _gate_reaction.assign(r.size(), 0.0);
    const std::int32_t owned = _V->dofmap()->index_map->size_local()
                               * _V->dofmap()->index_map_bs();
    for (const std::int32_t d : _bc_gate->dof_indices().first)
      if (d < owned)
        _gate_reaction[d] = r[d];
    _gate_closed = false;
    _gate_fraction = fraction;
    rebuild(); // applies the support force
    return;
  }
  _gate_fraction = fraction;
  apply_gate_support();
}

void HopperModel::hold_unbalanced_force()
{
  if (_gate_closed)
    throw std::logic_error("hold_unbalanced_force: the gate is closed");
  _problem->set_nodal_force({}); // the residual of the body alone
  const auto& r = _problem->raw_residual().array();
  const std::int32_t owned = _V->dofmap()->index_map->size_local() * _V->dofmap()->index_map_bs();
  _gate_reaction.assign(r.size(), 0.0);
  std::copy(r.begin(), r.begin() + owned, _gate_reaction.begin());
  _gate_fraction = 1.0;
  apply_gate_support();
}

void HopperModel::apply_gate_support()
{
  std::vector<T> f(_gate_reaction);
  for (T& x : f)
    x *= _gate_fraction;
  _problem->set_nodal_force(std::move(f));
}

std::vector<std::int32_t> HopperModel::boundary_facets(int id) const
{
  std::vector<std::int32_t> facets;
  auto indices = _boundary->indices();
  auto values = _boundary->values();
  for (std::size_t i = 0; i < indices.size(); ++i)
    if (values[i] == id)
      facets.push_back(indices[i]);
  return facets;
}

void HopperModel::set_active_cells(const std::vector<std::int32_t>& cells)
{
  _active = cells;
  std::sort(_active.begin(), _active.end());
  _active.erase(std::unique(_active.begin(), _active.end()), _active.end());
  auto flag = _active_flag->x()->mutable_array();
  std::fill(flag.begin(), flag.end(), 0.0);
  for (std::int32_t c : _active)
    flag[_Q->dofmap()->cell_dofs(c)[0]] = 1.0;
  _active_flag->x()->scatter_fwd();
  _powder = _active;
  rebuild();
}

void HopperModel::set_air_cells(const std::vector<std::int32_t>& air)
{
  std::vector<char> is_air(_mesh->topology().index_map(2)->size_local(), 0);
  for (std::int32_t c : air)
    is_air[c] = 1;
  _powder.clear();
  for (std::int32_t c : _active)
    if (!is_air[c])
      _powder.push_back(c);
}

void HopperModel::rebuild()
{
  dolfinx::common::Timer timer("hopper: rebuild forms");
  const int tdim = _mesh->topology().dim();
  _cell_tags = std::make_shared<dm::MeshTags<std::int32_t>>(
      _mesh, tdim, _active, std::vector<std::int32_t>(_active.size(), ACTIVE));

  // Nitsche walls: wall facets of active cells (the powder there touches
  // the wall). Fixed walls are Dirichlet conditions instead.
  auto f_to_c = _mesh->topology().connectivity(tdim - 1, tdim);
  auto flag = _active_flag->x()->array();
  std::vector<std::int32_t> wall_facets, wall_values;
  if (_walls != WallCondition::fixed)
  {
    auto indices = _boundary->indices();
    auto values = _boundary->values();
    for (std::size_t i = 0; i < indices.size(); ++i)
      if ((values[i] == WALL_STRAIGHT or values[i] == WALL_CONVERGING)
          and flag[_Q->dofmap()->cell_dofs(f_to_c->links(indices[i])[0])[0]] > 0.5)
      {
        wall_facets.push_back(indices[i]);
        wall_values.push_back(values[i]);
      }
  }
  _wall_tags = std::make_shared<dm::MeshTags<std::int32_t>>(
      _mesh, tdim - 1, std::move(wall_facets), std::move(wall_values));

  // Dirichlet conditions. The gate holds both components, the symmetry
  // line x = 0 only u_x; dofs that no active cell touches are pinned.
  auto zero2 = std::make_shared<const df::Constant<T>>(std::vector<T>{0.0, 0.0});
  auto zero1 = std::make_shared<const df::Constant<T>>(0.0);
  _bc_gate = std::make_shared<const df::DirichletBC<T>>(
      zero2,
      _gate_closed ? df::locate_dofs_topological(*_V, tdim - 1, boundary_facets(OUTLET))
                   : std::vector<std::int32_t>{},
      _V);
  auto V0 = _V->sub({0});
  _bc_symmetry = std::make_shared<const df::DirichletBC<T>>(
      zero1, df::locate_dofs_topological(*V0, tdim - 1, boundary_facets(SYMMETRY)), V0);
  std::vector<std::int32_t> wall_dofs;
  if (_walls == WallCondition::fixed)
  {
    std::vector<std::int32_t> walls = boundary_facets(WALL_STRAIGHT);
    std::vector<std::int32_t> conv = boundary_facets(WALL_CONVERGING);
    walls.insert(walls.end(), conv.begin(), conv.end());
    std::sort(walls.begin(), walls.end());
    wall_dofs = df::locate_dofs_topological(*_V, tdim - 1, walls);
  }
  _bc_walls = std::make_shared<const df::DirichletBC<T>>(zero2, wall_dofs, _V);

  // Dof blocks touched by an active cell on any rank.
  auto dofmap = _V->dofmap();
  dolfinx::la::Vector<T> touched(dofmap->index_map, 1);
  auto t = touched.mutable_array();
  for (std::int32_t c : _active)
    for (std::int32_t d : dofmap->cell_dofs(c))
      t[d] = 1.0;
  touched.scatter_rev(std::plus<T>());
  touched.scatter_fwd();
  std::vector<std::int32_t> inactive;
  for (std::size_t d = 0; d < t.size(); ++d)
    if (t[d] == 0.0)
      inactive.push_back(static_cast<std::int32_t>(d));
  _bc_inactive = std::make_shared<const df::DirichletBC<T>>(zero2, inactive, _V);

  // Forms bound to the new tags (cheap: no code generation at run time).
  const DegreeForms f = plastic() ? plastic_forms_of_degree(_degree) : forms_of_degree(_degree);
  std::map<std::string, std::shared_ptr<const df::Function<T>>> coeffs
      = {{f.u_name, _u}, {"Ex", _material->Ex()}, {"Ey", _material->Ey()},
         {"rho", _material->rho()}};
  if (plastic())
  {
    const std::string k = _degree == 1 ? "_p1" : "_p2";
    coeffs["stress" + k] = _point_stress;
    coeffs["tangent" + k] = _point_tangent;
  }
  const std::map<df::IntegralType, const dm::MeshTags<int>*> subdomains
      = {{df::IntegralType::cell, _cell_tags.get()},
         {df::IntegralType::exterior_facet, _wall_tags.get()}};
  const std::map<std::string, std::shared_ptr<const df::Constant<T>>> constants(
      _constants.begin(), _constants.end());
  auto make = [&](ufcx_form* form, bool bilinear, std::shared_ptr<const df::FunctionSpace> test = nullptr)
  {
    std::vector<std::shared_ptr<const df::FunctionSpace>> spaces;
    if (form->rank >= 1)
      spaces.push_back(test ? test : _V);
    if (bilinear)
      spaces.push_back(_V);
    return std::make_shared<df::Form<T>>(df::create_form<T>(
        *form, spaces, coeffs, constants, subdomains, _mesh));
  };
  _F = make(f.F, false);
  _J = make(f.J, true);
  for (int i = 0; i < 4; ++i)
    _wall_force[i] = make(f.wall_force[i], false);
  _weight = make(form_equilibrium_weight, false);
  _wall_pressure = make(f.wall_pressure, false, _Q);
  _wall_shear = make(f.wall_shear, false, _Q);
  _wall_length = make(form_equilibrium_wall_length_cell, false, _Q);

  // Order matters for reactions: a dof on two parts belongs to the first.
  _problem = std::make_unique<NonlinearProblem>(
      _F, _J, _u, BCs{_bc_gate, _bc_walls, _bc_symmetry, _bc_inactive},
      inactive);
  if (!_gate_closed and !_gate_reaction.empty())
    apply_gate_support();
  if (plastic())
  {
    _load = make(_degree == 1 ? form_plastic_equilibrium_load_p1
                              : form_plastic_equilibrium_load_p2, false);
    _problem->set_load(_load);
    _problem->set_state_update([this] { _points->update(_active); });
    _problem->set_tangent_fallback([this] { _points->regularise_tangent(plasticity::kTangentBlend); });
  }
}

bool HopperModel::associated_wall_slip() const
{
  return _walls == WallCondition::coulomb and _constants.at("wall_law")->value[0] == 2.0;
}

plasticity::DiscreteBody HopperModel::limit_body(bool wall_friction) const
{
  if (!plastic() or _degree != 2)
    throw std::invalid_argument(
        "the static limit needs the Mohr-Coulomb model with P2 ([model] degree = 2)");
  if (_walls == WallCondition::slip)
    throw std::invalid_argument("the static limit takes fixed or Coulomb walls, not [walls] "
                                "condition = \"slip\" (a bilateral wall)");
  plasticity::DiscreteBody b;
  b.V = _V;
  b.cells = _active;
  b.supports = {_bc_gate, _bc_walls, _bc_symmetry, _bc_inactive};
  b.stress = std::make_shared<df::Function<T>>(_point_stress->function_space());
  b.tangent = std::make_shared<df::Function<T>>(_point_tangent->function_space());
  b.velocity = std::make_shared<df::Function<T>>(_V);
  b.velocity->name = "collapse velocity";
  const std::map<std::string, std::shared_ptr<const df::Function<T>>> coeffs
      = {{"stress_p2", b.stress}, {"tangent_p2", b.tangent}};
  const std::map<df::IntegralType, const dm::MeshTags<int>*> subdomains
      = {{df::IntegralType::cell, _cell_tags.get()}};
  auto make = [&](ufcx_form* form)
  {
    std::vector<std::shared_ptr<const df::FunctionSpace>> spaces(form->rank, _V);
    return std::make_shared<df::Form<T>>(
        df::create_form<T>(*form, spaces, coeffs, {}, subdomains, _mesh));
  };
  b.internal_force = make(form_plastic_equilibrium_limit_internal_p2);
  b.stiffness = make(form_plastic_equilibrium_limit_stiffness_p2);
  b.strain = std::make_shared<df::Expression<T>>(df::create_expression<T>(
      *expression_plasticity_strain_p2, {{"u_p2", b.velocity}}, {}, _mesh));
  dolfinx::la::Vector<T> f(_V->dofmap()->index_map, _V->dofmap()->index_map_bs());
  df::assemble_vector<T>(f.mutable_array(), *_load);
  f.scatter_rev(std::plus<T>());
  b.load.assign(f.array().begin(), f.array().end());
  if (_walls == WallCondition::coulomb)
  {
    auto indices = _wall_tags->indices();
    b.wall_facets.assign(indices.begin(), indices.end());
    b.wall_friction = wall_friction ? _constants.at("mu")->value[0] : 0.0;
    b.wall_adhesion = _constants.at("adhesion")->value[0];
  }
  return b;
}

NewtonReport HopperModel::solve(LinearSolver& solver,
                                const NewtonSettings& settings)
{
  auto u = _u->x()->mutable_array();
  const std::vector<T> u_start(u.begin(), u.end());
  NewtonReport report = _problem->solve(solver, settings);
  if (!report.converged and settings.fallbacks)
    report = friction_continuation(solver, settings, u_start, report);
  if (!report.converged and settings.fallbacks and plastic() and !_points->elastic()
      and !report.non_finite)
  {
    // Newton from the last iterate can cycle among plastic states; from
    // the elastic predictor of the same step it converges (the
    // cohesionless bin and case 1 measured so).
    std::copy(u_start.begin(), u_start.end(), u.begin());
    NewtonReport restart = solve_from_elastic_predictor(solver, settings);
    restart.iterations += report.iterations;
    if (restart.converged)
      restart.message = "converged from the elastic predictor after: " + report.message;
    else
      restart.message = report.message + "; from the elastic predictor: " + restart.message;
    report = restart;
  }
  return report;
}

NewtonReport HopperModel::solve_from_elastic_predictor(LinearSolver& solver,
                                                       const NewtonSettings& settings)
{
  _points->set_elastic(true);
  const NewtonReport predictor = _problem->solve(solver, settings);
  _points->set_elastic(false);
  if (!predictor.converged)
    return predictor;
  NewtonReport r = _problem->solve(solver, settings);
  r.iterations += predictor.iterations;
  return r;
}

NewtonReport HopperModel::friction_continuation(LinearSolver& solver,
                                                const NewtonSettings& settings,
                                                const std::vector<T>& u_start,
                                                const NewtonReport& report)
{
  auto u = _u->x()->mutable_array();
  const double mu = _constants.at("mu")->value[0];
  if (!report.iteration_limit or mu == 0.0)
    return report;

  // Semismooth Newton on Coulomb friction can cycle between stick and slip
  // states of wall facets when mu is large (mu = 2: a period-5 cycle at
  // ||F|| ~ 5e-3 ||F(0)||). Fallback: friction continuation, mu reached in
  // steps from a quarter of it, each step starting from the previous one
  // (the first from where the failed solve started).
  std::copy(u_start.begin(), u_start.end(), u.begin());
  constexpr int steps = 4;
  NewtonReport ramp;
  for (int k = 1; k <= steps; ++k)
  {
    _constants.at("mu")->value[0] = mu * k / steps;
    ramp = _problem->solve(solver, settings);
    if (!ramp.converged)
      break;
  }
  _constants.at("mu")->value[0] = mu;
  if (ramp.converged)
  {
    ramp.message = "converged by friction continuation after: " + report.message;
    ramp.iterations += report.iterations;
    return ramp;
  }
  std::copy(u_start.begin(), u_start.end(), u.begin());
  if (ramp.non_finite)
    return ramp; // a NaN is reported as such
  NewtonReport failed = report;
  failed.message += "; friction continuation (mu in " + std::to_string(steps)
                    + " steps) failed too: " + ramp.message;
  return failed;
}

Reactions HopperModel::reactions()
{
  MPI_Comm comm = _mesh->comm();
  Reactions R;
  R.weight = sum_over_ranks(comm, df::assemble_scalar(*_weight));
  auto force = [&](int i) { return sum_over_ranks(comm, df::assemble_scalar(*_wall_force[i])); };
  R.wall_straight = {force(0), force(1)};
  R.wall_converging = {force(2), force(3)};

  // At a constrained dof, the residual is the force of the support.
  auto r = _problem->raw_residual().array();
  std::vector<std::int8_t> counted(r.size(), 0);
  const std::int32_t owned = _V->dofmap()->index_map->size_local()
                             * _V->dofmap()->index_map_bs();
  auto sum_part = [&](const df::DirichletBC<T>& bc, std::array<double, 2>& out)
  {
    std::array<double, 2> local{0, 0};
    for (const std::int32_t d : bc.dof_indices().first)
    {
      if (d >= owned or counted[d]) // ghosts are counted by their owner
        continue;
      counted[d] = 1;
      local[d % 2] += r[d];
    }
    out = {sum_over_ranks(comm, local[0]), sum_over_ranks(comm, local[1])};
  };
  sum_part(*_bc_gate, R.gate);
  if (!_gate_closed and !_gate_reaction.empty())
  {
    // A gate being released (set_gate_support): what is left of its force.
    std::array<double, 2> local{0, 0};
    for (std::int32_t d = 0; d < owned; ++d)
      local[d % 2] += _gate_fraction * _gate_reaction[d];
    R.gate = {sum_over_ranks(comm, local[0]), sum_over_ranks(comm, local[1])};
  }
  sum_part(*_bc_walls, R.wall_fixed);
  sum_part(*_bc_symmetry, R.symmetry);
  return R;
}

void HopperModel::update_stress()
{
  dolfinx::common::Timer timer("hopper: stress");
  if (plastic())
  {
    // The cell means of the point stresses (the degree-2 rule's weights
    // are equal), and the plastic fields.
    const int npts = _points->points_per_cell();
    const std::vector<double>& sp = _points->stress();
    auto S = _stress->x()->mutable_array();
    auto zz = _sigma_zz->x()->mutable_array();
    for (std::int32_t c : _active)
    {
      std::array<double, 4> mean{0, 0, 0, 0};
      for (int q = 0; q < npts; ++q)
        for (int k = 0; k < 4; ++k)
          mean[k] += sp[4 * (static_cast<std::size_t>(c) * npts + q) + k] / npts;
      const std::int32_t d = _Q->dofmap()->cell_dofs(c)[0];
      S[4 * d + 0] = mean[0];
      S[4 * d + 1] = mean[3];
      S[4 * d + 2] = mean[3];
      S[4 * d + 3] = mean[1];
      zz[d] = mean[2];
    }
    update_plastic_fields();
    return;
  }
  if (!_stress_expression)
  {
    // Bound to the model's own fields, so it is made once and reused.
    const DegreeForms f = forms_of_degree(_degree);
    _stress_expression = std::make_unique<df::Expression<T>>(df::create_expression<T>(
        *f.stress, {{f.u_name, _u}, {"Ex", _material->Ex()}, {"Ey", _material->Ey()}},
        {{"nu", _constants.at("nu")}, {"plane_strain", _constants.at("plane_strain")}},
        _mesh));
    _sigma_zz_expression = std::make_unique<df::Expression<T>>(df::create_expression<T>(
        *expression_equilibrium_sigma_zz, {{"stress_cell", _stress}},
        {{"nu", _constants.at("nu")}, {"plane_strain", _constants.at("plane_strain")}},
        _mesh));
  }
  _stress->interpolate(*_stress_expression);
  _sigma_zz->interpolate(*_sigma_zz_expression);
}

void HopperModel::update_plastic_fields()
{
  const int npts = _points->points_per_cell();
  const std::vector<double>& ep = _points->plastic_strain();
  const std::vector<double>& lambda = _points->multiplier();
  const std::vector<char>& yielding = _points->plastic();
  auto e = _plastic_strain->x()->mutable_array();
  auto y = _yield_flag->x()->mutable_array();
  auto l = _multiplier->x()->mutable_array();
  std::fill(e.begin(), e.end(), 0.0);
  std::fill(y.begin(), y.end(), 0.0);
  std::fill(l.begin(), l.end(), 0.0);
  for (std::int32_t c : _active)
  {
    const std::int32_t d = _Q->dofmap()->cell_dofs(c)[0];
    for (int q = 0; q < npts; ++q)
    {
      const std::size_t p = static_cast<std::size_t>(c) * npts + q;
      // e_p = (xx, yy, zz, gamma_xy): e:e = xx^2 + yy^2 + zz^2 + gamma^2/2
      const double* a = &ep[4 * p];
      const double ee = a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + 0.5 * a[3] * a[3];
      e[d] += std::sqrt(2.0 / 3.0 * ee) / npts;
      l[d] += lambda[p] / npts;
      y[d] = std::max(y[d], yielding[p] ? 1.0 : 0.0);
    }
  }
}

void HopperModel::set_plastic_parameters(bool elastic, double strength_factor)
{
  _points->set_elastic(elastic);
  const PlasticSettings& s = _plastic_settings;
  const double phi = std::atan(std::tan(s.phi) / strength_factor);
  const double psi = _associated ? phi : std::min(s.psi, phi);
  auto E = _material->Ex()->x()->array();
  auto c = _material->cohesion()->x()->array();
  for (std::int32_t cell : _active)
  {
    const std::int32_t d = _Q->dofmap()->cell_dofs(cell)[0];
    plasticity::MohrCoulomb mc{c[d] / strength_factor, phi, psi, std::nullopt};
    if (s.tension_cutoff < 1.0)
      mc.tensile_strength = s.tension_cutoff * mc.apex();
    else if (_associated)
      mc.apex_rounding = _apex_rounding;
    _points->set_cell(cell, plasticity::Elastic{E[d], s.nu}, mc);
  }
}

void HopperModel::place_cells(const std::vector<std::int32_t>& cells)
{
  set_plastic_parameters();
  _u->x()->scatter_fwd();
  _points->update(_active);
  _points->place(cells);
}

void HopperModel::refresh_state()
{
  _u->x()->scatter_fwd();
  _points->update(_active);
}

void HopperModel::commit_state()
{
  _points->commit();
  update_plastic_fields();
}

double HopperModel::max_yield_excess() const
{
  const std::int32_t owned = _mesh->topology().index_map(2)->size_local();
  std::vector<std::int32_t> cells;
  for (std::int32_t c : _powder)
    if (c < owned)
      cells.push_back(c);
  double local = _points->max_yield_excess(cells), global = 0;
  MPI_Allreduce(&local, &global, 1, MPI_DOUBLE, MPI_MAX, _mesh->comm());
  return global;
}

std::array<double, 2> HopperModel::plastic_fractions() const
{
  const std::int32_t owned = _mesh->topology().index_map(2)->size_local();
  const int npts = _points->points_per_cell();
  const std::vector<double>& ep = _points->plastic_strain();
  std::array<double, 3> n{0, 0, 0}; // yielded now, ever, points
  for (std::int32_t c : _powder)
  {
    if (c >= owned)
      continue;
    for (int q = 0; q < npts; ++q)
    {
      const std::size_t p = static_cast<std::size_t>(c) * npts + q;
      n[0] += _points->plastic()[p];
      n[1] += (ep[4 * p] != 0 or ep[4 * p + 1] != 0 or ep[4 * p + 2] != 0 or ep[4 * p + 3] != 0);
      n[2] += 1;
    }
  }
  MPI_Allreduce(MPI_IN_PLACE, n.data(), 3, MPI_DOUBLE, MPI_SUM, _mesh->comm());
  return {n[0] / std::max(n[2], 1.0), n[1] / std::max(n[2], 1.0)};
}

CellShape cell_shape(const dm::Mesh& mesh, std::int32_t cell)
{
  const auto& x = mesh.geometry().x();
  auto nodes = mesh.geometry().dofmap().links(cell);
  const double* p0 = &x[3 * nodes[0]];
  const double* p1 = &x[3 * nodes[1]];
  const double* p2 = &x[3 * nodes[2]];
  return {(p0[0] + p1[0] + p2[0]) / 3, (p0[1] + p1[1] + p2[1]) / 3,
          0.5 * std::abs((p1[0] - p0[0]) * (p2[1] - p0[1]) - (p2[0] - p0[0]) * (p1[1] - p0[1]))};
}

std::vector<double> HopperModel::cell_heights() const
{
  std::vector<std::int32_t> cells(_mesh->geometry().dofmap().num_nodes());
  std::iota(cells.begin(), cells.end(), 0);
  const std::vector<double> mid = dm::compute_midpoints(*_mesh, 2, cells);
  std::vector<double> y(cells.size());
  for (std::size_t c = 0; c < y.size(); ++c)
    y[c] = mid[3 * c + 1];
  return y;
}

WallCells HopperModel::wall_cells()
{
  WallCells w;
  if (_walls == WallCondition::fixed)
    return w;
  auto assemble = [&](const df::Form<T>& form)
  {
    std::vector<T> b(_Q->dofmap()->index_map->size_local()
                     + _Q->dofmap()->index_map->num_ghosts(), 0.0);
    df::assemble_vector<T>(b, form);
    return b;
  };
  const std::vector<T> p = assemble(*_wall_pressure), tau = assemble(*_wall_shear),
                       len = assemble(*_wall_length);
  auto f_to_c = _mesh->topology().connectivity(1, 2);
  auto facets = _wall_tags->indices();
  auto parts = _wall_tags->values();
  const std::vector<double> mid = dm::compute_midpoints(*_mesh, 1, facets);
  for (std::size_t i = 0; i < facets.size(); ++i)
  {
    const std::int32_t c = f_to_c->links(facets[i])[0];
    const std::int32_t d = _Q->dofmap()->cell_dofs(c)[0];
    if (len[d] <= 0)
      continue;
    w.x.push_back(mid[3 * i]);
    w.y.push_back(mid[3 * i + 1]);
    w.part.push_back(parts[i]);
    w.length.push_back(len[d]);
    w.pressure.push_back(p[d] / len[d]);
    w.shear.push_back(tau[d] / len[d]);
    w.cell.push_back(c);
  }
  return w;
}

std::int64_t HopperModel::num_dofs_global() const
{
  return _V->dofmap()->index_map->size_global() * _V->dofmap()->index_map_bs();
}

std::int64_t HopperModel::num_powder_cells_global() const
{
  std::int64_t local = _powder.size(), global = 0;
  MPI_Allreduce(&local, &global, 1, MPI_INT64_T, MPI_SUM, _mesh->comm());
  return global;
}

std::int64_t HopperModel::num_active_cells_global() const
{
  const auto cmap = _mesh->topology().index_map(2);
  std::int64_t local = std::count_if(_active.begin(), _active.end(),
                                     [&](std::int32_t c) { return c < cmap->size_local(); });
  std::int64_t global = 0;
  MPI_Allreduce(&local, &global, 1, MPI_INT64_T, MPI_SUM, _mesh->comm());
  return global;
}

} // namespace hopper
