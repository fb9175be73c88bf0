// Plane-strain Mohr-Coulomb elastoplasticity on a DOLFINx mesh: the FE
// solver around the return mapping of mohr_coulomb.h.
//
// Discretisation (forms/plasticity.py): displacement P1 or P2; the state
// (stress, consistent tangent, plastic strain) lives at material points:
//   P1  one point per triangle (the strain is constant): DG0 coefficients;
//   P2  the 3 points of the degree-2 rule: DG1 coefficients whose values at
//       those points are the point values (nodal = V^-1 point values), read
//       by forms integrated with exactly that rule.
//
// Scheme: INCREMENTAL from the last converged (committed) state. For a
// Newton iterate u, at each point d_eps = eps(u) - eps_n and
// sigma = return_map(sigma_n + C d_eps): every iterate restarts from the
// committed state (no accumulation over iterations), so a failed step is
// rolled back by restoring u_n. The Jacobian uses the consistent tangent of
// that update (non-symmetric when psi != phi: LU, MUMPS by default).
//
// Usage: construct, add the Dirichlet conditions (set_bcs), set loads, then
// per load step: solve() -> commit() if it converged, else rollback().
#pragma once

#include "newton_solver.h"
#include "plasticity/material_points.h"
#include "plasticity/mohr_coulomb.h"

#include <dolfinx/fem/Constant.h>
#include <dolfinx/fem/Expression.h>
#include <dolfinx/fem/Form.h>
#include <dolfinx/fem/Function.h>
#include <dolfinx/fem/FunctionSpace.h>
#include <dolfinx/mesh/Mesh.h>
#include <dolfinx/mesh/MeshTags.h>

#include <memory>
#include <string>
#include <vector>

namespace hopper::plasticity
{

/// Facet tag of the uniform pressure load (forms/plasticity.py, LOAD).
constexpr int kLoadFacetTag = 1;

struct StepSettings
{
  /// Converged when ||R|| <= rtol * max(||F_ext||, ||reactions||) with R the
  /// residual on the free dofs.
  double rtol = 1e-8;
  int max_iterations = 30;
  int max_backtracks = 6;  // line search: 1, 1/2, ..., 1/2^6
  bool verbose = false;    // print the residual history of each step
  /// Chattering points: a material point whose state (elastic / plastic)
  /// has flipped this many times between accepted Newton iterates of the
  /// step enters the Jacobian with the elastic tangent for the rest of the
  /// step (the residual keeps the exact return mapping, so a converged
  /// state is the same equilibrium). 0: never (pure consistent tangent).
  /// Tried on the slope (psi = 0): the elastic-tangent iteration does not
  /// contract for non-associated flow, so it is off by default.
  int chatter_flips = 0;
  /// How a Newton step is damped (newton_solver.h): directional, so that
  /// an iterate near a limit load may move along the soft mechanism
  /// direction where ||R|| rises on the way (measured: the associated
  /// limit-load benchmarks reach the same or higher converged load factors,
  /// the searches in 40-71 % of the Newton iterations, docs/numerics.md). For
  /// non-associated flow see line_search_for.
  LineSearch line_search = LineSearch::directional;
};

/// The line search of a limit analysis: directional for associated flow
/// (the residual is an energy's gradient, the tangent symmetric), residual
/// backtracking for non-associated flow, where du . R is no energy's slope
/// and the directional search found lower, less converged limits.
inline LineSearch line_search_for(bool associated)
{
  return associated ? LineSearch::directional : LineSearch::residual;
}

struct StepReport
{
  bool converged = false;
  int iterations = 0;              // linear solves
  int blended_iterations = 0;      // of which with the tangent blended with 1e-3 C_el
                                   // (the consistent one was singular)
  int chattering_points = 0;       // points with the elastic tangent (chatter_flips)
  std::vector<double> residuals;   // ||R|| / reference before each solve, and the last
  double reference = 0;
  std::string message;
  bool non_finite = false;
  bool linear_solver_failed = false;  // any failed solve but a confirmed singular one
  bool singular = false;              // singular tangent confirmed (LinearSolveError)
  /// The linear solve ran but was inaccurate (||Ax - b|| > 1e-6 ||b||): an
  /// ill-conditioned tangent, as beyond collapse. (Counted in
  /// linear_solver_failed too.)
  bool ill_conditioned = false;
  // State of the last iterate (converged or not): the mechanism indicators.
  double plastic_fraction = 0;   // fraction of material points that yielded in this step
  double max_increment = 0;      // max |u - u_n| over the dofs
};

/// A body that is loaded in increments from a committed state (what the
/// collapse search, limit_analysis.h, drives): PlasticProblem here, the
/// hopper with its gate open in src/collapse.h.
class IncrementalProblem
{
public:
  virtual ~IncrementalProblem() = default;
  /// Newton from the current state for the current parameters; no commit.
  virtual StepReport solve(LinearSolver& solver, const StepSettings& settings) = 0;
  /// Accept the last solve as the committed state.
  virtual void commit() = 0;
  /// Back to the committed state.
  virtual void rollback() = 0;
  /// max |u| over the dofs (the scale of the runaway test), all ranks.
  virtual double max_displacement() const = 0;
};

class PlasticProblem : public IncrementalProblem
{
public:
  PlasticProblem(std::shared_ptr<dolfinx::mesh::Mesh> mesh, int degree,
                 const Elastic& elastic, const MohrCoulomb& material,
                 std::shared_ptr<const dolfinx::mesh::MeshTags<std::int32_t>> load_facets
                 = nullptr);
  ~PlasticProblem();
  PlasticProblem(const PlasticProblem&) = delete;
  PlasticProblem& operator=(const PlasticProblem&) = delete;

  std::shared_ptr<const dolfinx::fem::FunctionSpace> V() const { return _V; }
  std::shared_ptr<dolfinx::mesh::Mesh> mesh() const { return _mesh; }
  std::shared_ptr<dolfinx::fem::Function<T>> u() const { return _u; }
  int degree() const { return _degree; }

  /// The Dirichlet conditions (on V or its sub-spaces); their values may
  /// change between steps (e.g. a Constant that prescribes a displacement).
  void set_bcs(BCs bcs);
  const BCs& bcs() const { return _bcs; }
  /// Unit weight (N/m^3) times the gravity load factor, along -y.
  void set_unit_weight(double gamma);
  /// Uniform pressure on the facets tagged kLoadFacetTag (compression +).
  void set_pressure(double p);
  /// New strength parameters (strength reduction) for the next solve.
  void set_material(const MohrCoulomb& mc);
  const MohrCoulomb& material() const { return _mc; }
  const Elastic& elastic() const { return _el; }

  /// Newton from the current u (= u_n after commit/rollback) for the current
  /// loads and Dirichlet values. Does not commit.
  StepReport solve(LinearSolver& solver, const StepSettings& settings) override;
  /// Accept the last solve: u_n, sigma_n, eps_n, plastic strain <- current.
  void commit() override;
  /// Back to the committed state.
  void rollback() override;
  double max_displacement() const override;

  /// Raw residual F(u; v) (no BC rows) summed over the given (unrolled)
  /// dofs: at constrained dofs, the force the support exerts on the body.
  double reaction(const std::vector<std::int32_t>& dofs);

  /// Elastic reference: K_el u_el = F_ext with the UFL plane-strain
  /// stiffness (forms Jel_p{k}) and the current BCs; returns u_el.
  std::shared_ptr<dolfinx::fem::Function<T>> solve_elastic(LinearSolver& solver);

  // --- committed state at the material points (4 components each) ---------
  std::size_t num_points() const { return _points->committed_stress().size() / 4; }
  int points_per_cell() const { return _points->points_per_cell(); }
  const std::vector<double>& stress() const { return _points->committed_stress(); }
  const std::vector<double>& plastic_strain() const { return _points->plastic_strain(); }
  /// Points whose accumulated plastic strain is non-zero.
  double plastic_fraction_total() const;
  /// Largest yield-function value (MC or cut-off) of the committed stresses,
  /// relative to max(c, 1 Pa) (round-off when the state is admissible).
  double max_yield_excess() const;

private:
  double assemble_residual();      // BC rows = u - g, returns ||R||
  void assemble_jacobian(const dolfinx::fem::Form<T>& J);
  double reaction_norm();          // || raw residual at constrained dofs ||

  std::shared_ptr<dolfinx::mesh::Mesh> _mesh;
  std::shared_ptr<const dolfinx::mesh::MeshTags<std::int32_t>> _load_facets;
  int _degree;
  Elastic _el;
  MohrCoulomb _mc;
  std::shared_ptr<const dolfinx::fem::FunctionSpace> _V, _S, _C;
  std::shared_ptr<dolfinx::fem::Function<T>> _u, _u_n, _stress, _tangent;
  std::shared_ptr<dolfinx::fem::Constant<T>> _gamma, _pressure, _E, _nu;
  std::shared_ptr<dolfinx::fem::Form<T>> _F, _J, _Fext, _Jel;
  /// The state at the material points (every cell, local and ghost).
  std::unique_ptr<MaterialPoints> _points;
  BCs _bcs;
  // Linear algebra.
  std::unique_ptr<dolfinx::la::Vector<T>> _b, _du;
  Vec _b_petsc = nullptr, _du_petsc = nullptr;
  std::unique_ptr<dolfinx::la::petsc::Matrix> _A;
};

} // namespace hopper::plasticity
