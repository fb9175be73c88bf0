// The cone program of the static limit (static_limit.h): one interior-point
// solve of lambda(F), its workspace and its operators. Internal to
// static_limit.cpp and cone_program.cpp: the searches in F are in the
// first, the method in the second.
#pragma once

#include "plasticity/second_order_cone.h"
#include "plasticity/static_limit.h"

#include <dolfinx/la/petsc.h>
#include <petscksp.h>

#include <memory>
#include <string>
#include <vector>

namespace hopper::plasticity
{
namespace df = dolfinx::fem;
namespace dl = dolfinx;

namespace cone_program
{
/// Row-major 2D view for Expression::eval.
struct Table
{
  std::vector<double> data;
  std::size_t cols = 0;
  double& operator()(std::size_t i, std::size_t j) { return data[i * cols + j]; }
};
} // namespace cone_program

/// The iterates and linear algebra of the interior-point method.
class StaticLimit::Workspace
{
public:
  explicit Workspace(const DiscreteBody& b);
  ~Workspace();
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
  Vec residual_petsc = nullptr, correction_petsc = nullptr;  // of the refined solves
  std::unique_ptr<dl::la::petsc::Matrix> M;
};

/// One cone program: the load factor lambda of the body for its strength
/// divided by F. Its data (the reduced cones, the load), its iterates,
/// residuals and scaling, and the operators that apply the FE's forms to
/// them; solve() is the interior-point iteration.
class StaticLimit::Program
{
public:
  Program(StaticLimit& limit, double F);
  ConeProgramResult solve(const ConeProgramSettings& settings);

private:
  struct Direction
  {
    std::vector<double> sig, z, zhat, t, zw, zwhat;
    double lambda = 0;
  };
  // --- the operators (the FE's forms; the walls' P2 edges by hand)
  void zero_supports(dl::la::Vector<T>& v) const;
  void strain(const dl::la::Vector<T>& v, std::vector<double>& e);
  void wall_rates(const dl::la::Vector<T>& v, std::vector<double>& r) const;
  void internal_force(const std::vector<double>& x, const std::vector<double>& t,
                      dl::la::Vector<T>& out);
  void solve_M(const dl::la::Vector<T>& b, dl::la::Vector<T>& x);
  // --- the method
  void start(bool warm_start);
  /// The residuals, the gap and the objectives of the iterate.
  void measure();
  /// The NT scaling and M's tangent; false (and why in `message`) where the
  /// iterate has left a cone.
  bool scale(int it);
  void assemble_M();
  soc::Vec P_times(std::size_t p, const double* x, bool transpose) const;
  void kkt_solve(const std::vector<double>& bx, const std::vector<double>& bxw, double bl,
                 const dl::la::Vector<T>& by, const std::vector<double>& bz,
                 const std::vector<double>& bzw, Direction& d, dl::la::Vector<T>& dy);
  void newton(const std::vector<double>& bz, const std::vector<double>& bzw, int refinements);
  double step_length(const std::vector<double>& ds_, const std::vector<double>& dz_,
                     const std::vector<double>& dsw_, const std::vector<double>& dzw_) const;
  /// Mehrotra's predictor and corrector, and the step along the corrector.
  void step(double step_fraction);

  // --- the body (StaticLimit's)
  const DiscreteBody& _body;
  const std::vector<WallPoint>& _wall;
  const std::vector<double>& _weights;
  const std::vector<double>& _vinv;
  const std::vector<std::int32_t>& _support_dofs;
  const std::int32_t _local_cells;
  const double _S;
  std::shared_ptr<dolfinx::fem::Function<T>> _mechanism;
  Iterate& warm;        // the warm start kept for the next program
  Workspace& w;
  const std::vector<std::int32_t>& cells;
  const int npts;
  const std::size_t N;  // material points (Q3 cones)
  const std::size_t K;  // wall points
  const int nv, nc;     // per wall point: variables, linear cones
  MPI_Comm comm;
  int rank = 0;
  double cones = 0;
  // --- the program: the reduced strength per point h_p = (2 c cos(phi) /
  // S, 0, 0) and sin(phi); the wall's linear cones G_w t + s = h_w
  std::vector<double> h0, sp;
  double Gw[3][2] = {};
  std::vector<double> hw;      // per wall point and linear cone
  std::vector<double>& wall_normal;  // StaticLimit's: t_n of the solution
  double f_norm = 0, h_norm = 0;
  std::vector<double> point4;  // the point stresses' coefficient
  cone_program::Table strain_values;         // e4 at the points (strain())
  KSP ksp;
  double worst_backward_error = 0;
  PetscReal M_norm = 0;        // of this iteration's M (set where it is assembled)
  std::vector<char> held;      // the supports' dofs as a mask
  // --- the iterate, its residuals and scaling
  std::vector<double> sig, s, z, tw, sw, zw;
  double lambda = 0;
  std::vector<double> e_y, r_d, r_g, wr_y, r_dw, r_gw;
  double gap = 0, hz = 0, rd_lambda = 0, rp_norm = 0, primal = 0, dual = 0, rel_gap = 0;
  std::vector<soc::Scaling> W;
  std::vector<soc::Vec> lam;
  std::vector<double> Pm, tangent, dw, lw, Pw, Hw;
  static constexpr int slot[3] = {0, 1, 3};
  std::string message;
  double fMf = 0;
  // --- the Newton directions
  std::vector<double> Asig, e_dy, wr_dy, Aw, bz_hat, gw_, bzw_hat;
  Direction d, c;
  std::vector<double> Rx, Rz, Rxw, Rzw;
  std::vector<double> ds, ds_a, dz_a, dsw, dsw_a, dzw_a, bz, bzw, lrcw;
  std::vector<soc::Vec> lrc;
};

} // namespace hopper::plasticity
