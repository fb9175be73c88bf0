// What a run is asked to do: the case file (geometry, mesh, walls, model,
// solver, output) and the material file (the powder's laws), both TOML.
// Every number here comes from a data file; none is hidden in the code.
#pragma once

#include <cmath>

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace hopper
{
/// Newton iterations per step of the collapse analysis ([opening]
/// newton_max_iterations). Near the limit the semismooth Newton plateaus
/// before it converges, so a smaller cap takes stalls for the limit: on
/// case 1 (flow consolidation, 40/10 mm) F is 0.745 / 0.783 / 0.791 /
/// 0.799 / 0.799 at 40 / 80 / 150 / 300 / 600 (docs/numerics.md).
inline constexpr int kCollapseNewtonCap = 150;
/// [opening] marginal_factor's default: an arch whose bracket ends at or
/// below it is reported at the margin (the model's own error of F = 1:
/// Newton's cap ~1 %, the mesh ~2.5 %, a later round's 5 % bracket).
inline constexpr double kMarginalFactor = 1.05;

/// Powder laws (docs/model.md section 3); stresses in Pa, densities in kg/m^3.
struct Material
{
  std::filesystem::path file;
  std::string name;
  // Bulk density rho = a ln(s) + b, floored at rho0; s floored at s_min.
  double density_a, density_b, rho0, s_min;
  // Young's modulus E = a exp(b rho), floored at E0.
  double modulus_a, modulus_b, E0;
  double nu;       // Poisson ratio nu_xy
  double m;        // yield-locus gradient tan(phi)
  double c0, c1;   // cohesion c = c0 + c1 s1
  /// Mohr-Coulomb plasticity ([model] material = "mohr_coulomb"): the
  /// dilatancy angle psi (deg, 0 <= psi <= phi = atan m; psi = phi is
  /// associated flow) and the tensile strength as a fraction of the apex
  /// c/m of the locus (1: the apex, no cut below it; 0: no tension at all).
  double dilatancy_angle = 0.0;
  double tension_cutoff = 1.0;
  /// phi = atan(m), the friction angle of the yield locus (degrees).
  double friction_angle_deg() const { return std::atan(m) * 180.0 / M_PI; }
  double delta;    // effective angle of internal friction (deg)
  /// Shear-tester (ring shear) results the laws are traced to.
  struct ShearTest
  {
    std::vector<double> s1, sigma_c, m, c, rho, delta;
  } shear_test;
};

/// The wedge hopper slice of docs/model.md section 2 (metres).
struct Geometry
{
  double width;             // straight section, full width
  double outlet_width;      // gate, full width
  double height_straight;
  double height_converging;
  bool full = false;        // false: half model x >= 0 with a symmetry line

  /// Half angle of the converging section from the vertical (degrees).
  double half_angle_deg() const;
  double height() const { return height_straight + height_converging; }
};

struct MeshSettings
{
  /// A user's own gmsh mesh; when empty the hopper is meshed from the geo.
  std::optional<std::filesystem::path> file;
  std::filesystem::path geometry_file; // parametric .geo (default: meshes/)
  double size_bulk, size_outlet, size_transition, refine_radius;
  /// Refuse to generate a mesh estimated to have more triangles than this.
  double max_cells = 2e6;
  /// Beyond this estimate, meshing prints progress lines on rank 0 (not a
  /// case key: a wait of more than a few seconds is always announced).
  double progress_cells = 2e5;
  /// Where the case was read, for messages about the mesh it produces: the
  /// case file, and "file:line" of each [geometry] and [mesh] key by its
  /// name ("height_straight", "size_bulk", ...; absent: a default).
  std::filesystem::path case_file;
  std::map<std::string, std::string> sources;
};

enum class WallCondition
{
  fixed,   ///< u = 0 on the walls (Dirichlet)
  slip,    ///< frictionless, u.n = 0 imposed weakly by Nitsche's method
  coulomb  ///< unilateral contact with Coulomb friction (Nitsche)
};

struct WallSettings
{
  WallCondition condition;
  double friction_angle;  // phi_w (deg)
  double adhesion;        // a_w (Pa): wall yield locus tau = a_w + mu sigma_n
  double gamma0;          // Nitsche: gamma = gamma0 E / h
  int theta;              // Nitsche variant: 1, 0, -1
  /// Coulomb walls: the slip opens the wall by mu |slip| (the associated
  /// rule: a verification of the limit analysis, bench/static_limit.py)
  /// instead of slipping without dilating (the physical wall, the default).
  bool associated_slip = false;
  /// The wall friction coefficient the model uses: tan(phi_w) on Coulomb
  /// walls, 0 on frictionless (slip) and fixed walls.
  double mu() const
  {
    return condition == WallCondition::coulomb ? std::tan(friction_angle * M_PI / 180.0) : 0.0;
  }
  /// ... as an angle (deg): phi_w on Coulomb walls, else 0.
  double model_friction_angle_deg() const
  {
    return condition == WallCondition::coulomb ? friction_angle : 0.0;
  }
};

/// Filling layer by layer with the outlet closed (docs/model.md section 5).
struct FillingSettings
{
  int layers;                // geometric layers, by cell centroid height
  bool air;                  // the source's scheme: unfilled cells are "air"
  double air_density, air_modulus; // its properties (rho 1.2, E 1.4e5)
  bool lagged;               // the source's scheme: properties lag one step
  double tolerance;          // fixed point: max |change of ln E, ln rho|
  int max_iterations;        // fixed-point iterations per layer
  /// Acceleration of the fixed point: "none", "aitken" (one relaxation
  /// factor for all cells, Irons-Tuck) or "anderson" (multi-secant over the
  /// last anderson_depth iterates: docs/model.md section 5).
  std::string acceleration = "aitken";
  int anderson_depth = 5;
  /// The moduli from the stress (docs/model.md section 4): "isotropic",
  /// Ex = Ey = E(rho(s_mean)); "orthotropic", the published Ex = E(rho(s_h)),
  /// Ey = E(rho(s_v)), clamped; "stress_ratio", sqrt(Ex Ey) = E(rho(s_mean))
  /// and Ey/Ex a bounded function of s_v/s_h (docs/orthotropic_closure.md).
  std::string closure = "isotropic";
  bool anisotropic() const { return closure != "isotropic"; }
  double max_anisotropy;     // bound of Ey/Ex (and Ex/Ey): the clamp, or the saturation
  int output_every;          // XDMF every n-th layer (the last always)
};

/// Opening the outlet and the cascade of failure (docs/model.md section 7).
struct OpeningSettings
{
  bool enabled;              // false: stop after filling
  /// "brittle": the source's removal cascade (elastic); "collapse": the
  /// strength-reduction factor of safety with the gate open (plasticity).
  std::string model = "brittle";
  bool collapse() const { return model == "collapse"; }
  /// The consolidation the strength follows at opening (collapse only):
  /// "filling", each cell's history of the filling with the gate closed
  /// (the source's); "flow", the powder has been flowing: s1 in the
  /// converging section from Jenike's radial stress field (Jenike's B_min
  /// assumes it; docs/model.md section 15).
  std::string consolidation = "filling";
  bool flow_consolidation() const { return consolidation == "flow"; }
  /// The flow rule of the collapse search: "associated" (psi = phi, the
  /// default: the limit is unique and Newton reaches it) or "material" (the
  /// material's dilatancy angle; docs/model.md section 15).
  std::string flow_rule = "associated";
  /// The Newton damping of the collapse analysis (newton_solver.h
  /// LineSearch): "directional" (a step may follow a soft mechanism
  /// direction, so Newton stops short of the limit less often),
  /// "residual" (backtracking on ||R||, as the filling), or "auto" (the
  /// default: directional with the associated flow rule, residual with the
  /// material's; plastic_problem.h line_search_for).
  std::string line_search = "auto";
  /// Newton iterations per load step of the collapse analysis (the gate
  /// release and the search; kCollapseNewtonCap by default).
  int newton_max_iterations = kCollapseNewtonCap;
  /// A stalled step (the cap reached, no solver error) tried again with the
  /// other line search before it is judged (CollapseSettings).
  bool retry_stalled_steps = false;
  /// The discrete static limit beside the search (CollapseSettings::static_limit).
  bool static_limit = true;
  /// F and the mechanism from the static limit alone (CollapseSettings).
  bool search_by_static_limit = false;
  /// The static limit's lower end beside the wall's fixed point (CollapseSettings).
  bool static_limit_bracket = true;
  /// F and the verdict from the static limit where the search falls short (CollapseSettings).
  bool static_limit_overrules = true;
  double unloading_factor;   // E at opening = factor x E of filling (>= 1)
  bool clip_tension;         // the source: tensile stresses set to 0 first
  /// The failure indicator's Mohr circle: the largest of the three principal
  /// stresses (sigma_zz included; always in plane strain), or the in-plane
  /// one (the source's, plane stress only).
  bool principal_failure;
  bool region;               // cascade: whole failed region (else front)
  int max_steps;             // bound on cascade steps
  /// Collapse: analyses in rounds, the collapsed dome or channel fallen
  /// out before the next (1: the first collapse decides; collapse.h).
  int max_rounds = 10;
  /// Collapse: where it stands, cells at the tension cut-off on the
  /// cavity's surface tear off (CollapseSettings::tearing).
  bool tearing = true;
  /// Collapse: the rest after a collapse restarts from zero stress with the
  /// gate closed ("restart") or goes on from the round's equilibrium
  /// ("continue"; CollapseSettings::rest_continues).
  std::string rest_after_collapse = "restart";
  /// Collapse: the apex of the yield surface rounded (CollapseSettings).
  double apex_rounding = 0;
  int output_every;          // XDMF every n-th cascade step (the last always)
  // Verdict "mass flow" when the failure reached the transition and at least
  // this fraction of the converging-wall cells fell, or this much of the
  // powder fell at all.
  double mass_flow_wall_fraction;
  double mass_flow_fallen_fraction;
  /// Collapse: an arch with no equilibrium at or below this F is reported
  /// at the margin (CollapseSettings::marginal_factor).
  double marginal_factor = kMarginalFactor;
};

struct OutputSettings
{
  bool plots;                // PNG pictures (python3-matplotlib)
  std::string progress;      // "auto" (a line per step on a terminal), "always", "never"
  /// No terminal report at the end of a run (not a case key: `hopper chart`
  /// runs many and prints a line for each).
  bool quiet = false;
};

struct ModelSettings
{
  int degree;                 // Lagrange degree of the displacement, 1 or 2
  std::string formulation;    // "plane_stress" (the source's) or "plane_strain"
  bool plane_strain() const { return formulation == "plane_strain"; }
  /// "elastic" (the source's) or "mohr_coulomb" (elastoplastic, plane strain).
  std::string material = "elastic";
  bool plastic() const { return material == "mohr_coulomb"; }
  double gravity;             // m/s^2
};

struct SolverSettings
{
  double newton_rtol;         // ||F|| <= rtol ||F(u = 0)||
  int newton_max_iterations;
  std::vector<std::pair<std::string, std::string>> petsc_options;
  /// "file:line: [solver.petsc] name" of each option (same order): the file
  /// that writes it, for a message about a value PETSc refuses.
  std::vector<std::string> petsc_sources;
};

struct Case
{
  std::filesystem::path file;
  std::string title;
  Geometry geometry;
  MeshSettings mesh;
  WallSettings walls;
  FillingSettings filling;
  OpeningSettings opening;
  ModelSettings model;
  OutputSettings output;
  SolverSettings solver;
  Material material;
};

/// Read and validate a material file; throws InputError.
Material read_material(const std::filesystem::path& file);

/// Read and validate a case file (and the material it names).
Case read_case(const std::filesystem::path& file);

std::string to_string(WallCondition c);

} // namespace hopper
