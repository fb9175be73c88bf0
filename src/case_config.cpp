#include "case_config.h"
#include "config_reader.h"

#include <fmt/format.h>

#include <cmath>
#include <limits>

#ifndef HOPPER_DEFAULT_GEO
#define HOPPER_DEFAULT_GEO "meshes/wedge_hopper.geo"
#endif

namespace hopper
{

double Geometry::half_angle_deg() const
{
  return std::atan((width - outlet_width) / (2.0 * height_converging)) * 180.0
         / M_PI;
}

std::string to_string(WallCondition c)
{
  switch (c)
  {
  case WallCondition::fixed: return "fixed";
  case WallCondition::slip: return "slip";
  default: return "coulomb";
  }
}

Material read_material(const std::filesystem::path& file)
{
  const toml::table t = parse_toml_with_base(file);
  TableReader top(t, file, "");
  Material m;
  m.file = file;
  m.name = top.string("name").value_or(file.stem().string());

  TableReader density = top.table("density", true);
  m.density_a = density.number("a", Range::positive());
  m.density_b = density.number("b", Range::any());
  m.rho0 = density.number("rho0", Range::positive());
  m.s_min = density.number("s_min", 1.0, Range::positive());
  density.finish();

  TableReader modulus = top.table("modulus", true);
  m.modulus_a = modulus.number("a", Range::positive());
  m.modulus_b = modulus.number("b", Range::non_negative());
  m.E0 = modulus.number("E0", Range::positive());
  modulus.finish();

  TableReader elasticity = top.table("elasticity", true);
  // nu < 0.5 keeps the plane-stress law positive definite for Ex = Ey.
  m.nu = elasticity.number("nu", Range{-1.0, 0.5, true, true});
  elasticity.finish();

  TableReader strength = top.table("strength", true);
  m.m = strength.number("m", Range::positive());
  m.c0 = strength.number("c0", Range::non_negative());
  m.c1 = strength.number("c1", Range::non_negative());
  m.delta = strength.number("delta", Range::open(0.0, 90.0));
  // Read by the Mohr-Coulomb model only; psi <= phi is checked below.
  m.dilatancy_angle = strength.number("dilatancy_angle", 0.0, Range{0.0, 90.0, true, false});
  m.tension_cutoff = strength.number("tension_cutoff", 1.0, Range{0.0, 1.0, true, true});
  if (m.dilatancy_angle > m.friction_angle_deg() + 1e-12)
    strength.fail("dilatancy_angle", "= " + std::to_string(m.dilatancy_angle)
                                         + " deg exceeds the friction angle atan(m) = "
                                         + std::to_string(m.friction_angle_deg())
                                         + " deg (allowed: 0 <= psi <= phi)");
  strength.finish();

  TableReader st = top.table("shear_test", true);
  m.shear_test.s1 = st.numbers("s1", 2, Range::positive());
  const std::size_t n = m.shear_test.s1.size();
  auto column = [&](const std::string& key, Range r)
  {
    std::vector<double> v = st.numbers(key, 2, r);
    if (v.size() != n)
      st.fail(key, "has " + std::to_string(v.size()) + " values; s1 has "
                       + std::to_string(n));
    return v;
  };
  m.shear_test.sigma_c = column("sigma_c", Range::non_negative());
  m.shear_test.m = column("m", Range::positive());
  m.shear_test.c = column("c", Range::non_negative());
  m.shear_test.rho = column("rho", Range::positive());
  m.shear_test.delta = column("delta", Range::open(0.0, 90.0));
  st.finish();

  top.finish();
  return m;
}

Case read_case(const std::filesystem::path& file)
{
  const toml::table t = parse_toml_with_base(file);
  TableReader top(t, file, "");
  Case c;
  c.file = file;
  c.title = top.string("title").value_or(file.stem().string());
  const std::filesystem::path material_file = top.path("material");

  TableReader g = top.table("geometry", true);
  Geometry& geo = c.geometry;
  geo.width = g.number("width", Range::positive());
  geo.outlet_width
      = g.number("outlet_width", Range{0.0, geo.width, true, true});
  geo.height_straight = g.number("height_straight", Range::non_negative());
  geo.height_converging = g.number("height_converging", Range::positive());
  geo.full = g.choice("model", "half", {"half", "full"}) == "full";
  g.finish();

  TableReader msh = top.table("mesh");
  if (msh.has("file"))
  {
    c.mesh.file = msh.path("file");
    std::error_code ec;
    const auto st = std::filesystem::status(*c.mesh.file, ec);
    if (!std::filesystem::exists(st))
      msh.fail("file", "= \"" + c.mesh.file->string() + "\": mesh file not found");
    if (std::filesystem::is_directory(st))
      msh.fail("file", "= \"" + c.mesh.file->string()
                           + "\": is a directory; a gmsh .msh file is required");
    if (!std::filesystem::is_regular_file(st))
      msh.fail("file", "= \"" + c.mesh.file->string()
                           + "\": is not a regular file; a gmsh .msh file is required");
  }
  c.mesh.geometry_file = msh.has("geometry_file")
                             ? msh.path("geometry_file")
                             : std::filesystem::path(HOPPER_DEFAULT_GEO);
  const double L = geo.height();
  c.mesh.size_bulk = msh.number("size_bulk", 0.01, Range{0.0, L, true, false});
  c.mesh.size_outlet = msh.number("size_outlet", c.mesh.size_bulk / 4,
                                  Range{0.0, c.mesh.size_bulk, true, false});
  c.mesh.size_transition
      = msh.number("size_transition", c.mesh.size_bulk / 4,
                   Range{0.0, c.mesh.size_bulk, true, false});
  c.mesh.refine_radius = msh.number("refine_radius", 0.1, Range::positive());
  c.mesh.max_cells = msh.number("max_cells", 2e6, Range::closed(1.0, 1e9));
  msh.finish();
  // Where each key that shapes the generated mesh is written: a mesh gmsh
  // cannot make from them is reported against these, not the .msh.
  c.mesh.case_file = file;
  for (const char* k : {"width", "outlet_width", "height_straight", "height_converging", "model"})
    c.mesh.sources[k] = g.has(k) ? g.where(k) : "default";
  for (const char* k : {"size_bulk", "size_outlet", "size_transition", "refine_radius",
                        "max_cells", "geometry_file"})
    c.mesh.sources[k] = msh.has(k) ? msh.where(k) : "default";

  TableReader w = top.table("walls", true);
  const std::string wc = w.choice("condition", "coulomb", {"fixed", "slip", "coulomb"});
  c.walls.condition = wc == "fixed"  ? WallCondition::fixed
                      : wc == "slip" ? WallCondition::slip
                                     : WallCondition::coulomb;
  c.walls.friction_angle = w.number("friction_angle", Range{0.0, 90.0, false, true});
  c.walls.adhesion = w.number("adhesion", 0.0, Range::non_negative());
  c.walls.gamma0 = w.number("nitsche_gamma0", 100.0, Range::positive());
  c.walls.theta = w.integer("nitsche_theta", 1, -1, 1);
  c.walls.associated_slip
      = w.choice("flow_rule", "non_dilating", {"non_dilating", "associated"}) == "associated";
  if (c.walls.associated_slip and c.walls.condition != WallCondition::coulomb)
    w.fail("flow_rule", "= \"associated\" is a rule of the Coulomb wall's slip: it needs "
                        "condition = \"coulomb\"");
  w.finish();

  TableReader f = top.table("filling");
  // The defaults are the benchmarked ones (bench/results/bench.md: the
  // fastest configuration under 1 % wall-pressure error), so a case without
  // [filling] runs as cases/case1.toml does (a test checks it).
  c.filling.layers = f.integer("layers", 1, 1, 100000);
  c.filling.air = f.choice("unfilled", "inactive", {"inactive", "air"}) == "air";
  c.filling.air_density = f.number("air_density", 1.2, Range::positive());
  c.filling.air_modulus = f.number("air_modulus", 1.4e5, Range::positive());
  c.filling.lagged
      = f.choice("update", "fixed_point", {"fixed_point", "lagged"}) == "lagged";
  c.filling.tolerance = f.number("tolerance", 1e-2, Range::open(0.0, 1.0));
  c.filling.max_iterations = f.integer("max_iterations", 30, 1, 1000);
  c.filling.acceleration = f.choice("acceleration", "aitken", {"aitken", "anderson", "none"});
  c.filling.anderson_depth = f.integer("anderson_depth", 5, 1, 50);
  c.filling.closure
      = f.choice("closure", "isotropic", {"isotropic", "orthotropic", "stress_ratio"});
  c.filling.max_anisotropy = f.number("max_anisotropy", 5.0, Range{1.0, 1e6, false, false});
  c.filling.output_every = f.integer("output_every", 1, 1, 100000);
  f.finish();

  TableReader op = top.table("opening");
  c.opening.enabled = op.boolean("enabled", true);
  c.opening.model = op.choice("model", "brittle", {"brittle", "collapse"});
  c.opening.consolidation = op.choice("consolidation", "filling", {"filling", "flow"});
  c.opening.flow_rule = op.choice("flow_rule", "associated", {"associated", "material"});
  c.opening.line_search = op.choice("line_search", "auto", {"auto", "directional", "residual"});
  c.opening.newton_max_iterations
      = op.integer("newton_max_iterations", kCollapseNewtonCap, 5, 10000);
  c.opening.retry_stalled_steps = op.boolean("retry_stalled_steps", false);
  c.opening.static_limit = op.boolean("static_limit", true);
  c.opening.search_by_static_limit
      = op.choice("search", "newton", {"newton", "static_limit"}) == "static_limit";
  c.opening.static_limit_bracket = op.boolean("static_limit_bracket", true);
  c.opening.static_limit_overrules = op.boolean("static_limit_overrules", true);
  c.opening.unloading_factor = op.number("unloading_factor", 1.0, Range{1.0, 1e3, false, false});
  c.opening.clip_tension = op.boolean("clip_tension", false);
  // Decided below, with the formulation: "principal" is the default (and
  // the only choice) in plane strain, "in_plane" the source's in plane stress.
  const std::string failure_check
      = op.choice("failure_check", "formulation", {"formulation", "in_plane", "principal"});
  c.opening.region = op.choice("cascade", "region", {"region", "front"}) == "region";
  c.opening.max_steps = op.integer("max_steps", 500, 1, 1000000);
  c.opening.max_rounds = op.integer("max_rounds", 10, 1, 1000);
  c.opening.tearing = op.boolean("tearing", true);
  c.opening.rest_after_collapse
      = op.choice("rest_after_collapse", "restart", {"restart", "continue"});
  c.opening.apex_rounding = op.number("apex_rounding", 0.0, Range::closed(0.0, 0.5));
  c.opening.output_every = op.integer("output_every", 1, 1, 100000);
  c.opening.mass_flow_wall_fraction
      = op.number("mass_flow_wall_fraction", 0.5, Range{0.0, 1.0, true, false});
  c.opening.mass_flow_fallen_fraction
      = op.number("mass_flow_fallen_fraction", 0.9, Range{0.0, 1.0, true, false});
  c.opening.marginal_factor = op.number("marginal_factor", kMarginalFactor, Range::closed(1.0, 10.0));
  op.finish();

  TableReader o = top.table("output");
  c.output.plots = o.boolean("plots", true);
  c.output.progress = o.choice("progress", "auto", {"auto", "always", "never"});
  o.finish();
  if (c.output.progress == "never") // not even for a long meshing
    c.mesh.progress_cells = std::numeric_limits<double>::infinity();

  TableReader model = top.table("model");
  c.model.degree = model.integer("degree", 1, 1, 2);
  c.model.formulation
      = model.choice("formulation", "plane_stress", {"plane_stress", "plane_strain"});
  c.model.gravity = model.number("gravity", 9.81, Range::positive());
  c.model.material = model.choice("material", "elastic", {"elastic", "mohr_coulomb"});
  if (c.model.plastic())
  {
    // What the elastoplastic model is built for (docs/model.md section 13).
    if (!c.model.plane_strain())
      model.fail("material", "= \"mohr_coulomb\" needs formulation = \"plane_strain\" "
                             "(the return mapping is plane strain: sigma_zz is a principal "
                             "stress of the state)");
    if (c.walls.theta != 0 and c.walls.condition != WallCondition::fixed)
      w.fail("nitsche_theta", "= " + std::to_string(c.walls.theta)
                                  + " with material = \"mohr_coulomb\": the Nitsche terms "
                                    "of theta != 0 vary with the tangent, which the Jacobian "
                                    "leaves out, and Newton then cycles (measured on case 1 at "
                                    "||F|| ~ 1e-5); use nitsche_theta = 0");
    if (c.filling.anisotropic())
      f.fail("closure", "= \"" + c.filling.closure + "\" is elastic only: the Mohr-Coulomb return "
                        "mapping in principal stresses needs isotropic elasticity; use "
                        "closure = \"isotropic\" with material = \"mohr_coulomb\"");
    if (c.filling.air)
      f.fail("unfilled", "= \"air\" is elastic only: unfilled cells have no strength; "
                         "use unfilled = \"inactive\" with material = \"mohr_coulomb\"");
    if (c.opening.enabled and !c.opening.collapse())
      op.fail("model", "= \"brittle\" (the default) is the elastic removal cascade; with "
                       "material = \"mohr_coulomb\" the opening is model = \"collapse\" (or "
                       "set enabled = false to fill only)");
  }
  else if (c.opening.enabled and c.opening.collapse())
    op.fail("model", "= \"collapse\" needs [model] material = \"mohr_coulomb\" (and "
                     "formulation = \"plane_strain\"): the factor of safety is that of a "
                     "plastic equilibrium");
  if (c.opening.flow_consolidation() and !(c.opening.enabled and c.opening.collapse()))
    op.fail("consolidation", "= \"flow\" is the strength of the collapse analysis (model = "
                             "\"collapse\", enabled = true); the brittle cascade uses the "
                             "filling's history");
  // The rounded return exists for associated flow with the cut-off at the
  // apex only (plasticity::MohrCoulomb::rounded); elsewhere it would be
  // ignored without a word.
  if (c.opening.apex_rounding > 0)
  {
    if (!(c.opening.enabled and c.opening.collapse()))
      op.fail("apex_rounding", "> 0 rounds the yield surface of the collapse analysis "
                               "(model = \"collapse\", enabled = true); the filling keeps the "
                               "sharp surface");
    if (c.opening.flow_rule != "associated")
      op.fail("apex_rounding", "> 0 needs flow_rule = \"associated\": the rounded return is "
                               "associated only");
  }
  if (failure_check == "in_plane" and c.model.plane_strain())
    op.fail("failure_check", "= \"in_plane\": in plane strain sigma_zz is one of the three "
                             "principal stresses the failure check sees; use \"principal\"");
  c.opening.principal_failure
      = failure_check == "principal" or (failure_check == "formulation" and c.model.plane_strain());
  model.finish();

  TableReader s = top.table("solver");
  c.solver.newton_rtol = s.number("newton_rtol", 1e-9, Range::open(0.0, 1.0));
  c.solver.newton_max_iterations
      = s.integer("newton_max_iterations", 50, 1, 10000);
  c.solver.petsc_options = s.string_map("petsc", &c.solver.petsc_sources);
  // Default linear solver: MUMPS LU (docs/numerics.md, "Linear solves"),
  // for the keys the case does not set.
  for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{
           {"ksp_type", "preonly"}, {"pc_type", "lu"}, {"pc_factor_mat_solver_type", "mumps"}})
  {
    bool given = false;
    for (const auto& option : c.solver.petsc_options)
      given = given or option.first == key;
    if (!given)
      c.solver.petsc_options.emplace_back(key, value);
  }
  // A default is written nowhere: its source says so.
  c.solver.petsc_sources.resize(c.solver.petsc_options.size(), "default");
  s.finish();

  top.finish();

  c.material = read_material(material_file);
  // Positive definiteness of the orthotropic law: nu^2 Ey/Ex < 1.
  const double limit = 1.0 / (c.material.nu * c.material.nu);
  if (c.filling.anisotropic() and !(c.filling.max_anisotropy < limit))
    throw InputError(f.where("max_anisotropy") + ": [filling] max_anisotropy = "
                     + std::to_string(c.filling.max_anisotropy)
                     + ": must be < 1/nu^2 = " + std::to_string(limit)
                     + " (nu of " + material_file.string()
                     + ") for a positive definite stiffness");
  // In plane strain (Ez = Ex, forms/powder_mechanics.py) the in-plane
  // stiffness stays positive definite while Ey/Ex < (1 - nu)/(2 nu^2).
  const double nu = c.material.nu;
  const double strain_limit = nu > 0 ? (1 - nu) / (2 * nu * nu) : INFINITY;
  if (c.filling.anisotropic() and c.model.plane_strain()
      and !(c.filling.max_anisotropy < strain_limit))
    throw InputError(f.where("max_anisotropy") + ": [filling] max_anisotropy = "
                     + std::to_string(c.filling.max_anisotropy)
                     + ": must be < (1 - nu)/(2 nu^2) = " + std::to_string(strain_limit)
                     + " in plane strain (nu of " + material_file.string()
                     + ") for a positive definite stiffness");
  if (c.opening.apex_rounding > 0 and c.material.tension_cutoff < 1.0)
    throw InputError(op.where("apex_rounding") + ": [opening] apex_rounding = "
                     + fmt::format("{:g}", c.opening.apex_rounding)
                     + " needs the tension cut-off at the apex ([strength] tension_cutoff "
                       "left out of " + material_file.string()
                     + "): a lower cut-off cuts the rounded tip off");
  return c;
}

} // namespace hopper
