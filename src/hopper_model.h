// The powder in the hopper as a finite-element model: displacement, the
// material state (rho, Ex, Ey, history), which cells hold powder, how the walls, the gate and
// the symmetry line hold it, and the forms of forms/equilibrium.py bound to
// all of these. Filling and the fall of failed cells only change the set of
// active cells; the model rebuilds tags, conditions and forms (~ms) and the
// physics stays in UFL.
#pragma once

#include "case_config.h"
#include "hopper_mesh.h"
#include "material_state.h"
#include "newton_solver.h"

#include <array>
#include <dolfinx/fem/Constant.h>
#include <dolfinx/fem/Expression.h>
#include <dolfinx/fem/FunctionSpace.h>
#include <memory>

namespace hopper
{
namespace plasticity
{
class MaterialPoints;
struct DiscreteBody;
}

/// The Mohr-Coulomb model's constants ([model] material = "mohr_coulomb");
/// E and c come cell by cell from the material state.
struct PlasticSettings
{
  double nu = 0.3;
  double phi = 0;           // friction angle (rad), tan(phi) = m
  double psi = 0;           // dilatancy angle (rad)
  double tension_cutoff = 1; // tensile strength / apex c cot(phi)
};

/// A triangle's centroid and area (local cell index; P1 geometry).
struct CellShape
{
  double x, y, area;
};
CellShape cell_shape(const dolfinx::mesh::Mesh& mesh, std::int32_t cell);
/// The region over the outlet that arch theory looks at: |x| <= B/2,
/// y <= B/2 (the outlet centred on x = 0).
inline bool over_outlet(const CellShape& s, double outlet_width)
{
  return std::abs(s.x) <= 0.5 * outlet_width and s.y <= 0.5 * outlet_width;
}

/// Forces on the powder (N per metre of depth), x and y components.
struct Reactions
{
  double weight = 0;                     // int rho g over active cells
  std::array<double, 2> gate{0, 0};      // Dirichlet gate (outlet closed)
  std::array<double, 2> symmetry{0, 0};  // x only
  std::array<double, 2> wall_fixed{0, 0};        // Dirichlet walls
  std::array<double, 2> wall_straight{0, 0};     // Nitsche walls, int lambda
  std::array<double, 2> wall_converging{0, 0};
  std::array<double, 2> total() const;
  /// |sum of vertical support forces - weight| / weight.
  double vertical_imbalance() const;
};

/// Wall cells of the active powder: what the wall carries, per cell.
struct WallCells
{
  std::vector<double> x, y;        // midpoint of the cell's wall facet
  std::vector<int> part;           // WALL_STRAIGHT or WALL_CONVERGING
  std::vector<double> length;      // wall facet length
  std::vector<double> pressure;    // wall normal pressure (compression +)
  std::vector<double> shear;       // wall shear on the powder, up the wall +
  std::vector<std::int32_t> cell;  // local cell index
};

class HopperModel
{
public:
  HopperModel(const HopperMesh& mesh, const Case& c);
  ~HopperModel();

  // --- Mohr-Coulomb plasticity (plastic() only) ----------------------------
  // The stress is the return mapping's at the material points, incremental
  // from the committed state (src/plasticity/material_points.h). Cells that
  // become active are placed stress free (place_cells); a converged layer
  // is committed (commit_state).
  bool plastic() const { return static_cast<bool>(_points); }
  /// E (= Ex) and the cohesion of every active cell, from the material
  /// state; `elastic`: no return mapping (the fixed point's predictor).
  /// `strength_factor` F divides c and tan(phi) (strength reduction; psi is
  /// capped at the reduced phi).
  void set_plastic_parameters(bool elastic = false, double strength_factor = 1.0);
  /// From now on psi = phi (reduced with it), whatever the material's
  /// dilatancy: the collapse search's associated flow rule.
  void set_associated_flow(bool on) { _associated = on; }
  /// The apex rounding of the yield surface with associated flow
  /// (plasticity::MohrCoulomb::apex_rounding; 0: the sharp surface).
  void set_apex_rounding(double eps) { _apex_rounding = eps; }
  /// New powder: stress free in the current displacement.
  void place_cells(const std::vector<std::int32_t>& cells);
  void commit_state();
  /// Re-evaluate the material points for the current displacement (after
  /// the displacement was set from outside, e.g. a rollback).
  void refresh_state();
  const plasticity::MaterialPoints& points() const { return *_points; }
  plasticity::MaterialPoints& points() { return *_points; }
  /// The active powder as the cone program of its discrete static limit
  /// sees it (src/plasticity/static_limit.h): the same P2 space and points,
  /// its weight, the gate, symmetry and fixed walls as supports, Coulomb
  /// walls as traction cones (`wall_friction` false: with their adhesion
  /// alone, the lower end of a non-dilating wall's bracket). Throws for
  /// walls it cannot take (frictionless bilateral "slip").
  plasticity::DiscreteBody limit_body(bool wall_friction = true) const;
  /// The Mohr-Coulomb friction angle (rad) and tensile strength (a
  /// fraction of the apex c cot(phi)) of the powder.
  double friction_angle() const { return _plastic_settings.phi; }
  double tension_cutoff() const { return _plastic_settings.tension_cutoff; }
  /// Coulomb walls whose slip follows the associated rule ([walls]
  /// flow_rule = "associated"); false for every other wall.
  bool associated_wall_slip() const;
  bool coulomb_walls() const { return _walls == WallCondition::coulomb; }
  /// Largest yield excess of the committed state over the owned powder
  /// cells, relative to the stress scale (round-off when admissible).
  double max_yield_excess() const;
  /// Fraction of the powder's material points that yield in the state last
  /// evaluated (after a commit: the committed step), and that ever yielded
  /// (committed plastic strain).
  std::array<double, 2> plastic_fractions() const;
  /// Per cell (DG0, for output): equivalent plastic strain
  /// sqrt(2/3 e_p:e_p) (cell mean), 1 where a point yields in the state
  /// last evaluated, the accumulated plastic multiplier (cell mean).
  std::shared_ptr<const dolfinx::fem::Function<T>> plastic_strain() const { return _plastic_strain; }
  std::shared_ptr<const dolfinx::fem::Function<T>> yield_flag() const { return _yield_flag; }
  std::shared_ptr<const dolfinx::fem::Function<T>> plastic_multiplier() const { return _multiplier; }

  /// Cells (local indices) that hold powder; all others are inactive, their
  /// dofs pinned at zero and left out of every integral.
  void set_active_cells(const std::vector<std::int32_t>& cells);
  /// Close or open the outlet gate (Dirichlet u = 0 on the outlet facets).
  void set_gate_closed(bool closed);
  /// Open the gate gradually: its support becomes a nodal force, `fraction`
  /// of the reaction it exerted when it was last closed (1: the same
  /// equilibrium, 0: fully open). The first call measures the reaction and
  /// opens the gate; set_gate_closed(true) closes it again.
  void set_gate_support(double fraction);
  /// Cells just removed from an equilibrium (tearing): the force they
  /// exerted on the rest, the residual of the current state, becomes the
  /// support force that set_gate_support(fraction) releases, at fraction 1
  /// (the same equilibrium). The gate must be open.
  void hold_unbalanced_force();
  bool gate_closed() const { return _gate_closed; }

  /// Equilibrium for the current active set and fields. Where Newton
  /// fails, and settings.fallbacks: friction continuation, then (with
  /// plasticity) the restart from the elastic predictor.
  NewtonReport solve(LinearSolver& solver, const NewtonSettings& settings);
  /// Plasticity: the same increment with the return mapping off, then
  /// elastoplastic Newton from that elastic state.
  NewtonReport solve_from_elastic_predictor(LinearSolver& solver,
                                            const NewtonSettings& settings);
  Reactions reactions();
  /// Evaluate the stress expression into the DG0 tensor field.
  void update_stress();
  /// Per-cell wall pressure and shear (Nitsche walls; empty if fixed).
  WallCells wall_cells();
  /// Height of each local cell's centroid (filling layers are geometric).
  std::vector<double> cell_heights() const;
  const std::vector<std::int32_t>& active_cells() const { return _active; }
  /// The source's scheme keeps unfilled cells in the assembly as "air":
  /// active cells that are not powder (no material laws, no history).
  void set_air_cells(const std::vector<std::int32_t>& air);
  /// Active cells that hold powder (all active cells unless air is used).
  const std::vector<std::int32_t>& powder_cells() const { return _powder; }

  std::shared_ptr<dolfinx::mesh::Mesh> mesh() const { return _mesh; }
  std::shared_ptr<const dolfinx::mesh::MeshTags<std::int32_t>> boundary() const
  {
    return _boundary;
  }
  std::shared_ptr<dolfinx::fem::Function<T>> displacement() const { return _u; }
  std::shared_ptr<dolfinx::fem::Function<T>> stress() const { return _stress; }
  /// Density, moduli, stress history and cohesion per cell: read by the
  /// forms and every stage; written by the filling (the material laws) and
  /// the opening's unloading modulus only.
  const MaterialState& material() const { return *_material; }
  MaterialState& material() { return *_material; }
  /// Failure indicator F = R_g - R_F at opening (DG0; fails where F >= 0).
  std::shared_ptr<dolfinx::fem::Function<T>> failure() const { return _failure; }
  /// The out-of-plane stress of the last update_stress (0 in plane stress).
  std::shared_ptr<const dolfinx::fem::Function<T>> sigma_zz() const { return _sigma_zz; }
  std::shared_ptr<dolfinx::fem::FunctionSpace> cell_space() const { return _Q; }
  /// 1 in active cells, 0 elsewhere (for output).
  std::shared_ptr<dolfinx::fem::Function<T>> active_flag() const { return _active_flag; }
  std::int64_t num_dofs_global() const;
  std::int64_t num_active_cells_global() const;
  std::int64_t num_powder_cells_global() const;
  int degree() const { return _degree; }

private:
  void rebuild();
  std::vector<std::int32_t> boundary_facets(int id) const;

  std::shared_ptr<dolfinx::mesh::Mesh> _mesh;
  std::shared_ptr<const dolfinx::mesh::MeshTags<std::int32_t>> _boundary;
  int _degree;
  WallCondition _walls;
  std::shared_ptr<dolfinx::fem::FunctionSpace> _V, _Q, _S;
  std::shared_ptr<dolfinx::fem::Function<T>> _u, _stress, _active_flag, _failure, _sigma_zz;
  std::unique_ptr<MaterialState> _material;
  bool _gate_closed = true;
  std::vector<T> _gate_reaction;   // owned gate dofs' reaction when it was opened
  double _gate_fraction = 0;
  std::map<std::string, std::shared_ptr<dolfinx::fem::Constant<T>>> _constants;

  std::vector<std::int32_t> _active;   // sorted local cell indices
  std::vector<std::int32_t> _powder;   // active and not air
  std::shared_ptr<dolfinx::mesh::MeshTags<std::int32_t>> _cell_tags,
      _wall_tags;
  std::shared_ptr<dolfinx::fem::Form<T>> _F, _J, _weight, _wall_pressure,
      _wall_shear, _wall_length;
  /// Wall force functionals: straight x, y; converging x, y.
  std::array<std::shared_ptr<dolfinx::fem::Form<T>>, 4> _wall_force;
  std::shared_ptr<const dolfinx::fem::DirichletBC<T>> _bc_gate, _bc_symmetry,
      _bc_walls, _bc_inactive;
  std::unique_ptr<NonlinearProblem> _problem;
  std::unique_ptr<dolfinx::fem::Expression<T>> _stress_expression, _sigma_zz_expression; // made once

  // Plasticity (null when elastic).
  PlasticSettings _plastic_settings;
  bool _associated = false;
  double _apex_rounding = 0;
  std::unique_ptr<plasticity::MaterialPoints> _points;
  std::shared_ptr<dolfinx::fem::Function<T>> _point_stress, _point_tangent, _plastic_strain,
      _yield_flag, _multiplier;
  std::shared_ptr<dolfinx::fem::Form<T>> _load;
  void update_plastic_fields();
  void apply_gate_support();   // the nodal force of a gate being released
  NewtonReport friction_continuation(LinearSolver& solver, const NewtonSettings& settings,
                                     const std::vector<T>& u_start, const NewtonReport& failed);
};

} // namespace hopper
