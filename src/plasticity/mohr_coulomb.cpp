// Mohr-Coulomb + tension cut-off return mapping in principal stresses.
// See mohr_coulomb.h for the model, the sign convention and the references.
//
// How the return works (perfect plasticity, every surface a plane in
// principal stress space; [dSN] sect. 8.2, [CDA] 2006/2007):
//
// 1. Elastic predictor: the caller's trial stress. Its in-plane 2x2 block is
//    diagonalised (mean p, radius R, angle theta of the Mohr circle); the zz
//    stress is the third principal value. The three are sorted x1 >= x2 >= x3.
//    An isotropic return keeps the trial's principal axes and (weakly) its
//    ordering ([dSN] sect. 8.2: the "sextant" argument), so the whole return
//    happens in the sorted sextant and the result is rotated back with the
//    trial's eigenvectors.
//
// 2. In the sextant the admissible set is bounded by six planes a_j . s <= k_j
//    (mohr_coulomb.h, enum Plane); plane j flows along b_j (the gradient of
//    its potential). With a set A of active planes, backward Euler gives
//        y = x - D sum_{i in A} dl_i b_i,   a_j . y = k_j (j in A)
//    where D = lambda 1 1^T + 2 mu I is the principal elastic stiffness. That
//    is linear: G dl = a_j . x - k_j with G_ji = a_j . D b_i, a 1x1, 2x2 or 3x3
//    solve, i.e. a closed-form projection along D b in the elastic metric
//    (for psi = phi the closest point in the energy norm).
//    Its derivative is constant in the region:
//        dy/dx = I - (D B) G^-1 A^T.                                   (*)
//
// 3. The candidate sets, tried in this order:
//      {M}          main plane          [dSN] main-plane return
//      {T1}         cut-off plane
//      {M, M12}     left edge  (s1 = s2) [dSN] edge return
//      {M, M23}     right edge (s2 = s3)
//      {M, T1}      MC/cut-off edge (s1 = t on the main plane)
//      {T1, T2}     cut-off edge (s1 = s2 = t)
//    A set is accepted when its multipliers are >= 0 and the result is
//    admissible (ordering s1 >= s2 >= s3 kept, f <= 0, s1 <= t): the
//    Kuhn-Tucker conditions of the multi-surface problem ([CDA] 2006: a
//    return is valid iff it lies on the surface and its trial is in the
//    region spanned by the return directions D b_i of the active planes).
//    For psi = phi the projection is unique, so any accepted set is the
//    answer; for psi < phi the tests check by sampling that exactly one set
//    is accepted (the regions partition the space, [CDA] 2007).
//    If none is accepted the stress goes to a corner (vertex) v, where three
//    or more planes meet: the MC apex (t = apex only), the cut-off apex
//    (t, t, t), the left corner (t, t, s3*) and the right corner
//    (t, s3*, s3*), s3* = (t(1 + sin phi) - 2c cos phi) / (1 - sin phi).
//    The vertex is the answer when the plastic strain D^-1 (x - v) lies in
//    the cone of the flow vectors of all planes active at v (found by trying
//    every independent triple: in 3-D a vector in a finite cone lies in the
//    cone of some three of its generators, Caratheodory). dy/dx = 0 there.
//
// 4. Consistent tangent. sigma(trial) is an isotropic tensor function: its
//    principal values y(x) (derivative (*)) and the trial's eigenvectors.
//    With the zz axis fixed, only the in-plane pair (a, b) can rotate; the
//    derivative of the eigenprojections gives the spin term ([dSN] appendix
//    A, the 2-D formula for dY/dX of an isotropic function):
//        d sigma = sum_ij (dy_i/dx_j) E_i dx_j + (y_a - y_b)/(x_a - x_b) dE_a
//    written below through p, R, theta. (y_a - y_b)/(x_a - x_b) is computed
//    from the plastic strain so that it stays accurate for close x_a, x_b; for
//    x_a = x_b exactly it is replaced by its limit
//    (J_aa - J_ab - J_ba + J_bb)/2. A tie always lands in a region symmetric
//    in a and b (elastic, an edge, a corner, or the cut-off plane with the
//    tie in s2 = s3), where that is J_aa - J_ab, the factor of the
//    repeated-eigenvalue formula of [dSN] appendix A.
//    The zz direction never rotates: xz and yz stay zero, so a tie between zz
//    and an in-plane value needs no special treatment.
//    Finally d sigma / d eps = (d sigma / d trial) C.
//
// The doubtful corner of the model: with psi < phi the MC planes alone cannot
// return a hydrostatic trial beyond the apex (for psi = 0 every MC flow vector
// is deviatoric, so no multipliers reach it: the return has no solution). The
// cut-off planes, which flow associatively, supply the volumetric flow there;
// that is why they are kept even at t = apex, where they remove no admissible
// stress. For psi = phi they change nothing (their normals at the apex lie in
// the MC normal cone already).

#include "plasticity/mohr_coulomb.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace hopper::plasticity
{

namespace
{

constexpr double kInf = std::numeric_limits<double>::infinity();
// Relative tolerance of the region checks (multiplier signs, ordering,
// admissibility), times the stress scale of the point. Round-off of the
// closed-form returns is ~1e-15 relative; 1e-12 accepts a boundary case in
// both neighbouring regions (same stress to that accuracy) rather than none.
constexpr double kRel = 1e-12;

double dot(const Vec3& u, const Vec3& v) { return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]; }

// Principal elastic stiffness D v = lambda tr(v) 1 + 2 mu v, and its inverse.
Vec3 D_times(const Elastic& el, const Vec3& v)
{
  const double l = el.lambda(), m = el.mu(), tr = v[0] + v[1] + v[2];
  return {l * tr + 2 * m * v[0], l * tr + 2 * m * v[1], l * tr + 2 * m * v[2]};
}
Vec3 Dinv_times(const Elastic& el, const Vec3& v)
{
  const double tr = v[0] + v[1] + v[2];
  Vec3 r{};
  for (int i = 0; i < 3; ++i)
    r[i] = ((1 + el.nu) * v[i] - el.nu * tr) / el.E;
  return r;
}

// Gaussian elimination with partial pivoting for n <= 3. Returns false for a
// (numerically) singular matrix.
bool solve(int n, std::array<std::array<double, 3>, 3> A, std::array<double, 3> b,
           std::array<double, 3>& x)
{
  double amax = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      amax = std::max(amax, std::abs(A[i][j]));
  if (!(amax > 0))
    return false;
  for (int k = 0; k < n; ++k)
  {
    int p = k;
    for (int i = k + 1; i < n; ++i)
      if (std::abs(A[i][k]) > std::abs(A[p][k]))
        p = i;
    if (std::abs(A[p][k]) <= 1e-13 * amax)
      return false;
    std::swap(A[k], A[p]);
    std::swap(b[k], b[p]);
    for (int i = k + 1; i < n; ++i)
    {
      const double f = A[i][k] / A[k][k];
      for (int j = k; j < n; ++j)
        A[i][j] -= f * A[k][j];
      b[i] -= f * b[k];
    }
  }
  for (int k = n - 1; k >= 0; --k)
  {
    double s = b[k];
    for (int j = k + 1; j < n; ++j)
      s -= A[k][j] * x[j];
    x[k] = s / A[k][k];
  }
  return true;
}

// The six planes of the sorted sextant: a_j . s <= k_j, flow b_j.
struct Planes
{
  std::array<Vec3, 6> a{}, b{};
  std::array<double, 6> k{};
  std::array<bool, 6> present{};
  double t = kInf;      // cut-off in force
  double apex = kInf;   // c cot(phi)
  double sin_phi = 0, cos_phi = 1;
};

Planes make_planes(const MohrCoulomb& mc)
{
  Planes P;
  const double sp = std::sin(mc.phi), cp = std::cos(mc.phi), sq = std::sin(mc.psi);
  P.sin_phi = sp;
  P.cos_phi = cp;
  P.apex = mc.apex();
  P.t = mc.tension();
  const double kmc = 2 * mc.c * cp;
  // f = (1 + sin phi) s_max - (1 - sin phi) s_min - 2 c cos phi ([dSN] sect. 8.2,
  // tension positive); the potential has psi for phi.
  P.a[M] = {1 + sp, 0, -(1 - sp)};
  P.b[M] = {1 + sq, 0, -(1 - sq)};
  P.a[M12] = {0, 1 + sp, -(1 - sp)};
  P.b[M12] = {0, 1 + sq, -(1 - sq)};
  P.a[M23] = {1 + sp, -(1 - sp), 0};
  P.b[M23] = {1 + sq, -(1 - sq), 0};
  P.k[M] = P.k[M12] = P.k[M23] = kmc;
  P.present[M] = P.present[M12] = P.present[M23] = true;
  const bool cut = std::isfinite(P.t);
  for (int j = 0; j < 3; ++j)
  {
    Vec3 e{0, 0, 0};
    e[j] = 1;
    P.a[T1 + j] = P.b[T1 + j] = e; // Rankine, associated
    P.k[T1 + j] = P.t;
    P.present[T1 + j] = cut;
  }
  return P;
}

double plane_value(const Planes& P, int j, const Vec3& s) { return dot(P.a[j], s) - P.k[j]; }

// Stress scale of a point: tolerances are relative to it.
double stress_scale(const Vec3& x, const MohrCoulomb& mc, const Planes& P)
{
  double s = std::max({std::abs(x[0]), std::abs(x[1]), std::abs(x[2]), mc.c});
  if (std::isfinite(P.t))
    s = std::max(s, std::abs(P.t));
  return std::max(s, std::numeric_limits<double>::min());
}

// Admissible in the sorted sextant: ordering kept, main MC plane and cut-off
// satisfied (the other planes are then satisfied too, being the same
// functions of a less extreme ordering).
bool admissible(const Planes& P, const Vec3& y, double tol)
{
  if (y[0] < y[1] - tol || y[1] < y[2] - tol)
    return false;
  if (plane_value(P, M, y) > tol)
    return false;
  if (P.present[T1] && plane_value(P, T1, y) > tol)
    return false;
  return true;
}

Mat3 identity3()
{
  Mat3 I{};
  for (int i = 0; i < 3; ++i)
    I[i][i] = 1;
  return I;
}

struct Candidate
{
  std::vector<int> planes;
  Region region;
  bool tie12, tie23;
};

// Return onto the planes of `cand` (1 or 2 of them); empty if inconsistent.
std::optional<detail::PrincipalReturn> try_linear(const Vec3& x, const Elastic& el,
                                                  const Planes& P, const Candidate& cand,
                                                  double tol)
{
  const int n = static_cast<int>(cand.planes.size());
  std::array<Vec3, 3> DB{};
  std::array<std::array<double, 3>, 3> G{};
  std::array<double, 3> r{}, dl{};
  for (int i = 0; i < n; ++i)
    DB[i] = D_times(el, P.b[cand.planes[i]]);
  for (int j = 0; j < n; ++j)
  {
    r[j] = plane_value(P, cand.planes[j], x);
    for (int i = 0; i < n; ++i)
      G[j][i] = dot(P.a[cand.planes[j]], DB[i]);
  }
  if (!solve(n, G, r, dl))
    return std::nullopt;
  const double tol_dl = tol / (2 * el.mu());
  for (int i = 0; i < n; ++i)
    if (dl[i] < -tol_dl)
      return std::nullopt;

  detail::PrincipalReturn out;
  out.region = cand.region;
  out.tie12 = cand.tie12;
  out.tie23 = cand.tie23;
  out.y = x;
  out.dep = {0, 0, 0};
  for (int i = 0; i < n; ++i)
  {
    const int j = cand.planes[i];
    out.multipliers[j] = std::max(dl[i], 0.0);
    for (int q = 0; q < 3; ++q)
    {
      out.y[q] -= dl[i] * DB[i][q];
      out.dep[q] += dl[i] * P.b[j][q];
    }
  }
  // The edge returns pin two principal values: make them exactly equal so
  // the ordering is exact and the rotation back sees the tie.
  if (cand.tie12)
    out.y[0] = out.y[1] = 0.5 * (out.y[0] + out.y[1]);
  if (cand.tie23)
    out.y[1] = out.y[2] = 0.5 * (out.y[1] + out.y[2]);
  if (!admissible(P, out.y, tol))
    return std::nullopt;

  // (*): J = I - (D B) G^-1 A^T. Columns of G^-1 A^T: solve G z = a-row.
  out.J = identity3();
  for (int q = 0; q < 3; ++q) // column q of A^T is (a_j[q])_j
  {
    std::array<double, 3> rhs{}, z{};
    for (int j = 0; j < n; ++j)
      rhs[j] = P.a[cand.planes[j]][q];
    solve(n, G, rhs, z);
    for (int p = 0; p < 3; ++p)
      for (int i = 0; i < n; ++i)
        out.J[p][q] -= DB[i][p] * z[i];
  }
  return out;
}

struct Vertex
{
  Vec3 v;
  Region region;
  bool tie12, tie23;
};

// The corners of the admissible set in the sorted sextant (coincident ones
// once: with t = apex all four are the apex).
std::vector<Vertex> vertices(const Planes& P, double tol)
{
  std::vector<Vertex> out;
  auto add = [&](const Vertex& w)
  {
    for (const auto& u : out)
      if (std::abs(u.v[0] - w.v[0]) <= tol && std::abs(u.v[1] - w.v[1]) <= tol
          && std::abs(u.v[2] - w.v[2]) <= tol)
        return;
    out.push_back(w);
  };
  const bool cut = P.present[T1];
  if (P.sin_phi > 0 && cut && P.t >= P.apex - tol)
    add({{P.apex, P.apex, P.apex}, Region::mc_apex, true, true});
  if (cut)
  {
    const double t = P.t;
    const double s3 = (t * (1 + P.sin_phi) - P.k[M]) / (1 - P.sin_phi);
    add({{t, t, t}, Region::tension_apex, true, true});
    add({{t, t, s3}, Region::mc_tension_left_corner, true, false});
    add({{t, s3, s3}, Region::mc_tension_right_corner, false, true});
  }
  return out;
}

// Return to vertex w, if the plastic strain lies in the cone of the flow
// vectors of the planes active there.
std::optional<detail::PrincipalReturn> try_vertex(const Vec3& x, const Elastic& el,
                                                  const Planes& P, const Vertex& w,
                                                  double tol)
{
  Vec3 dsig{x[0] - w.v[0], x[1] - w.v[1], x[2] - w.v[2]};
  const Vec3 dep = Dinv_times(el, dsig);
  std::vector<int> gen;
  for (int j = 0; j < 6; ++j)
    if (P.present[j] && std::abs(plane_value(P, j, w.v)) <= tol)
      gen.push_back(j);
  const double tol_dl = tol / (2 * el.mu());
  const int ng = static_cast<int>(gen.size());
  for (int i = 0; i < ng; ++i)
    for (int j = i + 1; j < ng; ++j)
      for (int k = j + 1; k < ng; ++k)
      {
        const std::array<int, 3> g{gen[i], gen[j], gen[k]};
        std::array<std::array<double, 3>, 3> B{};
        for (int q = 0; q < 3; ++q)
          for (int m = 0; m < 3; ++m)
            B[q][m] = P.b[g[m]][q];
        std::array<double, 3> dl{};
        if (!solve(3, B, dep, dl))
          continue;
        if (dl[0] < -tol_dl || dl[1] < -tol_dl || dl[2] < -tol_dl)
          continue;
        detail::PrincipalReturn out;
        out.y = w.v;
        out.J = Mat3{}; // the corner does not move
        out.dep = dep;
        for (int m = 0; m < 3; ++m)
          out.multipliers[g[m]] = std::max(dl[m], 0.0);
        out.region = w.region;
        out.tie12 = w.tie12;
        out.tie23 = w.tie23;
        return out;
      }
  return std::nullopt;
}

const std::vector<Candidate>& linear_candidates()
{
  static const std::vector<Candidate> c{
      {{M}, Region::mc_plane, false, false},
      {{T1}, Region::tension_plane, false, false},
      {{M, M12}, Region::mc_left_edge, true, false},
      {{M, M23}, Region::mc_right_edge, false, true},
      {{M, T1}, Region::mc_tension_edge, false, false},
      {{T1, T2}, Region::tension_edge, true, false},
  };
  return c;
}

bool present(const Planes& P, const Candidate& c)
{
  for (int j : c.planes)
    if (!P.present[j])
      return false;
  return true;
}

detail::PrincipalReturn elastic_return(const Vec3& x)
{
  detail::PrincipalReturn out;
  out.y = x;
  out.J = identity3();
  out.region = Region::elastic;
  return out;
}

bool is_elastic(const Planes& P, const Vec3& x)
{
  return plane_value(P, M, x) <= 0 && (!P.present[T1] || plane_value(P, T1, x) <= 0);
}

// Sorted descending with a permutation: xs[k] = x[perm[k]].
// --- the rounded surface (MohrCoulomb::apex_rounding) -----------------------
//
// f_j(y) = sin(phi) s_m(y) + sqrt(R_j(y)^2 + A^2) - c cos(phi), A = eps c cos(phi),
// with R_j linear: R_j = g_j . y. j = 0 is the sorted sextant's surface
// (g = (1/2 + s/6, -s/3, -1/2 + s/6), s = sin(phi)); j = 1 the one with y1 and
// y2 swapped (it meets j = 0 on the left edge y1 = y2), j = 2 with y2 and y3
// swapped (the right edge). Gradient n_j = (s/3) 1 + R_j / sqrt(R_j^2 + A^2) g_j,
// Hessian H_j = A^2 / (R_j^2 + A^2)^(3/2) g_j g_j^T. Associated flow.
//
// Return with the active surfaces S (the main one; or it and one neighbour,
// an edge): y - x + sum_S dl_j D n_j(y) = 0, f_j(y) = 0, by Newton on
// (y, dl) from (x, 0). The main surface is tried first; where its y leaves
// the ordering, the edge it crosses. Consistent tangent (implicit
// differentiation): with M = (I + sum dl_j D H_j)^-1 and N = [n_j],
//   dy/dx = M - M D N (N^T M D N)^-1 N^T M.
namespace rounded
{
struct Params
{
  double s = 0, A = 0, ccos = 0, lambda = 0, mu = 0;
  std::array<Vec3, 3> g{};
};

Params params(const Elastic& el, const MohrCoulomb& mc)
{
  Params P;
  P.s = std::sin(mc.phi);
  P.ccos = mc.c * std::cos(mc.phi);
  P.A = mc.apex_rounding * P.ccos;
  P.lambda = el.lambda();
  P.mu = el.mu();
  const double s = P.s;
  P.g[0] = {0.5 + s / 6, -s / 3, -0.5 + s / 6};
  P.g[1] = {-s / 3, 0.5 + s / 6, -0.5 + s / 6};
  P.g[2] = {0.5 + s / 6, -0.5 + s / 6, -s / 3};
  return P;
}

double value(const Params& P, int j, const Vec3& y)
{
  const double R = dot(P.g[j], y);
  return P.s * (y[0] + y[1] + y[2]) / 3 + std::hypot(R, P.A) - P.ccos;
}

Vec3 normal(const Params& P, int j, const Vec3& y, double& h)
{
  const double R = dot(P.g[j], y), q = std::hypot(R, P.A);
  const double w = q > 0 ? R / q : 0.0;
  h = q > 0 ? P.A * P.A / (q * q * q) : 0.0; // H_j = h g g^T
  Vec3 n{};
  for (int i = 0; i < 3; ++i)
    n[i] = P.s / 3 + w * P.g[j][i];
  return n;
}

Mat3 D_matrix(const Params& P)
{
  Mat3 D{};
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      D[i][k] = P.lambda + (i == k ? 2 * P.mu : 0.0);
  return D;
}

/// R >= 0 with R (1 + c1 / sqrt(R^2 + A^2)) = Rt (Rt >= 0, c1 >= 0): the
/// left side rises monotonically from 0, so Newton safeguarded by bisection.
double shrink(double Rt, double c1, double A)
{
  if (Rt <= 0)
    return 0;
  double lo = 0, hi = Rt, R = Rt / (1 + c1 / std::hypot(Rt, A));
  for (int it = 0; it < 100; ++it)
  {
    const double q = std::hypot(R, A), F = R * (1 + c1 / q) - Rt;
    (F > 0 ? hi : lo) = R;
    if (std::abs(F) <= 1e-15 * Rt or hi - lo <= 1e-15 * Rt)
      break;
    const double dF = 1 + c1 * A * A / (q * q * q);
    double next = R - F / dF;
    if (!(next > lo and next < hi))
      next = 0.5 * (lo + hi);
    R = next;
  }
  return R;
}

/// The return to the surfaces S = {0} (main), {0, 1} (left edge) or {0, 2}
/// (right edge), reduced to one equation in Lambda = sum dl: the volumetric
/// part of every flow vector is the same, (s/3) 1, and their deviatoric
/// parts scale with one w = R / sqrt(R^2 + A^2) (on an edge R_0 = R_j).
/// With D (s/3) 1 = K s 1 and D g = 2 mu g (g deviatoric):
///   main:  y = x - Lambda K s 1 - 2 mu Lambda w g_0,
///          R = g_0 . y  =>  R (1 + 2 mu |g_0|^2 Lambda / q) = R_0(x);
///   edge:  the tie (y1 = y2, or y2 = y3) fixes w (dl_0 - dl_j) = dx / (mu gamma),
///          gamma = (g_0 - g_j) . (e1 - e2) (resp. e2 - e3), so again
///          R (1 + mu (G_00 + G_0j) Lambda / q) = R_0(x) - dx (G_00 - G_0j) / gamma.
/// Then f(Lambda) = s (s_m(x) - Lambda K s) + sqrt(R^2 + A^2) - c cos(phi) falls
/// monotonically: Newton safeguarded by bisection on [0, f(0) / (K s^2)].
bool project(const Params& P, const Vec3& x, const std::vector<int>& S, Vec3& y,
             std::array<double, 2>& dl, double scale)
{
  const double s = P.s, K = P.lambda + 2 * P.mu / 3, mu = P.mu;
  const Vec3& g0 = P.g[S[0]];
  const double sm = (x[0] + x[1] + x[2]) / 3, R0 = dot(g0, x);
  double kappa = 2 * mu * dot(g0, g0), Rt = R0, dx = 0, gamma = 1;
  const bool edge = S.size() == 2;
  if (edge)
  {
    const Vec3& gj = P.g[S[1]];
    const int i1 = S[1] == 1 ? 0 : 1, i2 = i1 + 1; // the tied pair
    dx = x[i1] - x[i2];
    gamma = (g0[i1] - g0[i2]) - (gj[i1] - gj[i2]);
    const double Gaa = dot(g0, g0), Gab = dot(g0, gj);
    kappa = mu * (Gaa + Gab);
    Rt = R0 - dx * (Gaa - Gab) / gamma;
  }
  if (Rt < 0)
    return false;
  auto f_of = [&](double L, double& R)
  {
    R = shrink(Rt, kappa * L, P.A);
    return s * (sm - L * K * s) + std::hypot(R, P.A) - P.ccos;
  };
  double R = Rt;
  const double f0 = f_of(0.0, R);
  if (!(f0 > 0))
    return false;
  double lo = 0, hi = f0 / (K * s * s), L = 0.5 * hi;
  for (int it = 0; it < 200; ++it)
  {
    const double f = f_of(L, R);
    (f > 0 ? lo : hi) = L;
    if (std::abs(f) <= 1e-14 * scale or hi - lo <= 1e-16 * hi)
      break;
    const double q = std::hypot(R, P.A);
    const double dR = -(R * kappa / q) / (1 + kappa * L * P.A * P.A / (q * q * q));
    const double df = -K * s * s + (R / q) * dR;
    double next = L - f / df;
    if (!(next > lo and next < hi))
      next = 0.5 * (lo + hi);
    L = next;
  }
  f_of(L, R);
  const double q = std::hypot(R, P.A), w = q > 0 ? R / q : 0.0;
  if (!edge)
  {
    dl = {L, 0.0};
    for (int i = 0; i < 3; ++i)
      y[i] = x[i] - L * K * s - 2 * mu * L * w * g0[i];
    return true;
  }
  if (!(w > 0))
    return false;
  const double diff = dx / (mu * gamma * w); // dl_0 - dl_j
  dl = {0.5 * (L + diff), 0.5 * (L - diff)};
  const Vec3& gj = P.g[S[1]];
  for (int i = 0; i < 3; ++i)
    y[i] = x[i] - L * K * s - 2 * mu * w * (dl[0] * g0[i] + dl[1] * gj[i]);
  return true;
}

/// dy/dx at the converged (y, dl) of `project`.
Mat3 tangent(const Params& P, const std::vector<int>& S, const Vec3& y,
             const std::array<double, 2>& dl)
{
  const int m = int(S.size());
  const Mat3 D = D_matrix(P);
  // B = I + sum dl_a h_a D g_a g_a^T, M = B^-1 (3x3, by columns).
  std::array<std::array<double, 3>, 3> B{};
  std::array<Vec3, 2> nj{};
  for (int i = 0; i < 3; ++i)
    B[i][i] = 1.0;
  for (int a = 0; a < m; ++a)
  {
    double h = 0;
    nj[a] = normal(P, S[a], y, h);
    Vec3 Dg{};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k)
        Dg[i] += D[i][k] * P.g[S[a]][k];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k)
        B[i][k] += dl[a] * h * Dg[i] * P.g[S[a]][k];
  }
  Mat3 M{};
  for (int col = 0; col < 3; ++col)
  {
    std::array<double, 3> e{}, v{};
    e[col] = 1.0;
    solve(3, B, e, v);
    for (int i = 0; i < 3; ++i)
      M[i][col] = v[i];
  }
  // G = M D N (3 x m), S_ = N^T G (m x m), J = M - G S_^-1 N^T M.
  std::array<Vec3, 2> G{};
  for (int a = 0; a < m; ++a)
  {
    Vec3 Dn{};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k)
        Dn[i] += D[i][k] * nj[a][k];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k)
        G[a][i] += M[i][k] * Dn[k];
  }
  double Sm[2][2] = {{0, 0}, {0, 0}};
  for (int a = 0; a < m; ++a)
    for (int b = 0; b < m; ++b)
      Sm[a][b] = dot(nj[a], G[b]);
  double Si[2][2];
  if (m == 1)
    Si[0][0] = 1.0 / Sm[0][0];
  else
  {
    const double det = Sm[0][0] * Sm[1][1] - Sm[0][1] * Sm[1][0];
    Si[0][0] = Sm[1][1] / det;
    Si[1][1] = Sm[0][0] / det;
    Si[0][1] = -Sm[0][1] / det;
    Si[1][0] = -Sm[1][0] / det;
  }
  // N^T M (m x 3)
  std::array<Vec3, 2> NM{};
  for (int a = 0; a < m; ++a)
    for (int k = 0; k < 3; ++k)
      for (int i = 0; i < 3; ++i)
        NM[a][k] += nj[a][i] * M[i][k];
  Mat3 J = M;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < m; ++a)
        for (int b = 0; b < m; ++b)
          J[i][k] -= G[a][i] * Si[a][b] * NM[b][k];
  return J;
}
} // namespace rounded

std::array<int, 3> sort_desc(const Vec3& x)
{
  std::array<int, 3> p{0, 1, 2};
  std::stable_sort(p.begin(), p.end(), [&](int i, int j) { return x[i] > x[j]; });
  return p;
}

void check_finite(const Vec4& v, const char* what)
{
  for (double s : v)
    if (!std::isfinite(s))
    {
      std::ostringstream msg;
      msg << "plasticity: non-finite " << what << " (" << v[0] << ", " << v[1] << ", "
          << v[2] << ", " << v[3] << ")";
      throw std::invalid_argument(msg.str());
    }
}

} // namespace

// --- parameters ---------------------------------------------------------------

void Elastic::validate() const
{
  if (!(std::isfinite(E) && E > 0))
    throw std::invalid_argument("plasticity: E must be finite and > 0");
  if (!(nu > -1 && nu < 0.5))
    throw std::invalid_argument("plasticity: nu must be in (-1, 0.5)");
}

MohrCoulomb MohrCoulomb::from_degrees(double c, double phi_deg, double psi_deg,
                                      std::optional<double> t)
{
  const double d = std::numbers::pi / 180;
  return MohrCoulomb{c, phi_deg * d, psi_deg * d, t};
}

double MohrCoulomb::apex() const
{
  if (phi == 0)
    return kInf;
  return c * std::cos(phi) / std::sin(phi);
}

double MohrCoulomb::tension() const { return tensile_strength ? *tensile_strength : apex(); }

bool MohrCoulomb::rounded() const
{
  return apex_rounding > 0 and phi > 0 and psi == phi and c > 0
         and (!tensile_strength or *tensile_strength >= apex());
}

void MohrCoulomb::validate() const
{
  if (!(std::isfinite(c) && c >= 0))
    throw std::invalid_argument("plasticity: cohesion must be finite and >= 0");
  if (!(phi >= 0 && phi < std::numbers::pi / 2))
    throw std::invalid_argument("plasticity: friction angle must be in [0, 90) deg");
  if (!(psi >= 0 && psi <= phi))
    throw std::invalid_argument("plasticity: dilatancy angle must be in [0, phi]");
  if (!(apex_rounding >= 0 && apex_rounding < 1))
    throw std::invalid_argument("plasticity: apex rounding must be in [0, 1)");
  if (tensile_strength)
  {
    const double t = *tensile_strength, a = apex();
    if (!(std::isfinite(t) && t >= 0))
      throw std::invalid_argument("plasticity: tensile strength must be finite and >= 0");
    if (t > a * (1 + 1e-12))
      throw std::invalid_argument(
          "plasticity: tensile strength exceeds the apex c cot(phi)");
  }
}

std::string_view to_string(Region r)
{
  switch (r)
  {
  case Region::elastic: return "elastic";
  case Region::mc_plane: return "mc_plane";
  case Region::mc_left_edge: return "mc_left_edge";
  case Region::mc_right_edge: return "mc_right_edge";
  case Region::mc_apex: return "mc_apex";
  case Region::tension_plane: return "tension_plane";
  case Region::tension_edge: return "tension_edge";
  case Region::tension_apex: return "tension_apex";
  case Region::mc_tension_edge: return "mc_tension_edge";
  case Region::mc_tension_left_corner: return "mc_tension_left_corner";
  case Region::mc_tension_right_corner: return "mc_tension_right_corner";
  }
  return "?";
}

// --- elasticity ---------------------------------------------------------------

Mat4 elastic_matrix(const Elastic& el)
{
  const double l = el.lambda(), m = el.mu();
  Mat4 C{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      C[i][j] = l + (i == j ? 2 * m : 0);
  C[3][3] = m; // sigma_xy = mu gamma_xy
  return C;
}

Vec4 trial_stress(const Vec4& sigma_n, const Vec4& d_eps, const Elastic& el)
{
  const Mat4 C = elastic_matrix(el);
  Vec4 s = sigma_n;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      s[i] += C[i][j] * d_eps[j];
  return s;
}

// --- principal space ------------------------------------------------------------

namespace detail
{

std::vector<PrincipalReturn> consistent_returns(const Vec3& x, const Elastic& el,
                                                const MohrCoulomb& mc)
{
  const Planes P = make_planes(mc);
  const double tol = kRel * stress_scale(x, mc, P);
  std::vector<PrincipalReturn> out;
  if (is_elastic(P, x))
    out.push_back(elastic_return(x));
  for (const auto& c : linear_candidates())
    if (present(P, c))
      if (auto r = try_linear(x, el, P, c, tol))
        out.push_back(*r);
  for (const auto& w : vertices(P, tol))
    if (auto r = try_vertex(x, el, P, w, tol))
      out.push_back(*r);
  return out;
}

PrincipalReturn return_principal_rounded(const Vec3& x, const Elastic& el, const MohrCoulomb& mc)
{
  const rounded::Params P = rounded::params(el, mc);
  if (rounded::value(P, 0, x) <= 0)
    return elastic_return(x);
  const double scale = std::max({std::abs(x[0]), std::abs(x[2]), mc.c, 1e-300});
  const double tol = 1e-10 * scale;
  // The main surface; where its result leaves the ordering, the edge.
  const std::array<std::vector<int>, 3> sets{std::vector<int>{0}, std::vector<int>{0, 1},
                                             std::vector<int>{0, 2}};
  for (int k = 0; k < 3; ++k)
  {
    Vec3 y;
    std::array<double, 2> dl;
    if (!rounded::project(P, x, sets[k], y, dl, scale))
      continue;
    if (dl[0] < -tol or (k > 0 and dl[1] < -tol))
      continue;
    if (k == 0 and (y[0] < y[1] - tol or y[1] < y[2] - tol))
      continue;
    if (k == 1 and y[1] < y[2] - tol)
      continue;
    if (k == 2 and y[0] < y[1] - tol)
      continue;
    PrincipalReturn r;
    if (k == 1)
      y[0] = y[1] = 0.5 * (y[0] + y[1]);
    if (k == 2)
      y[1] = y[2] = 0.5 * (y[1] + y[2]);
    r.y = y;
    r.J = rounded::tangent(P, sets[k], y, dl);
    r.dep = Dinv_times(el, Vec3{x[0] - y[0], x[1] - y[1], x[2] - y[2]});
    r.multipliers[M] = std::max(dl[0], 0.0);
    if (k == 1)
      r.multipliers[M12] = std::max(dl[1], 0.0);
    if (k == 2)
      r.multipliers[M23] = std::max(dl[1], 0.0);
    r.region = k == 0 ? Region::mc_plane : k == 1 ? Region::mc_left_edge : Region::mc_right_edge;
    r.tie12 = k == 1;
    r.tie23 = k == 2;
    return r;
  }
  // (Not expected: the sharp surface's return, which lies within
  // eps c cos(phi) of it.)
  MohrCoulomb sharp = mc;
  sharp.apex_rounding = 0;
  return return_principal(x, el, sharp);
}

PrincipalReturn return_principal(const Vec3& x, const Elastic& el, const MohrCoulomb& mc)
{
  if (mc.rounded())
    return return_principal_rounded(x, el, mc);
  const Planes P = make_planes(mc);
  if (is_elastic(P, x))
    return elastic_return(x);
  const double tol = kRel * stress_scale(x, mc, P);
  for (const auto& c : linear_candidates())
    if (present(P, c))
      if (auto r = try_linear(x, el, P, c, tol))
        return *r;
  for (const auto& w : vertices(P, tol))
    if (auto r = try_vertex(x, el, P, w, tol))
      return *r;
  // Not reached for valid parameters (0 <= psi <= phi, cut-off planes
  // present whenever the apex is finite): the regions cover the space.
  std::ostringstream msg;
  msg.precision(17);
  msg << "plasticity: no consistent Mohr-Coulomb return for principal trial stress ("
      << x[0] << ", " << x[1] << ", " << x[2] << ")";
  throw std::runtime_error(msg.str());
}

} // namespace detail

// --- the 4-component update -----------------------------------------------------

Vec3 principal_stresses(const Vec4& s)
{
  const double p = 0.5 * (s[0] + s[1]), d = 0.5 * (s[0] - s[1]);
  const double R = std::hypot(d, s[3]);
  Vec3 x{p + R, p - R, s[2]};
  std::sort(x.begin(), x.end(), std::greater<>());
  return x;
}

YieldValues yield_values(const Vec4& stress, const MohrCoulomb& mc)
{
  const Planes P = make_planes(mc);
  const Vec3 x = principal_stresses(stress);
  return {plane_value(P, M, x), P.present[T1] ? plane_value(P, T1, x) : -kInf};
}

Result return_map(const Vec4& u, const Elastic& el, const MohrCoulomb& mc)
{
  el.validate();
  mc.validate();
  check_finite(u, "trial stress");

  // In-plane Mohr circle of the trial: centre p, radius R, direction
  // (c2, s2) = (cos 2 theta, sin 2 theta) of the major in-plane axis.
  const double p = 0.5 * (u[0] + u[1]), d = 0.5 * (u[0] - u[1]), s = u[3];
  const double R = std::hypot(d, s);
  const double c2 = R > 0 ? d / R : 1.0, s2 = R > 0 ? s / R : 0.0;

  // Labels: 0 = a (major in-plane), 1 = b (minor in-plane), 2 = z.
  const Vec3 xl{p + R, p - R, u[2]};
  const std::array<int, 3> perm = sort_desc(xl);
  std::array<int, 3> pos{}; // sorted position of each label
  for (int k = 0; k < 3; ++k)
    pos[perm[k]] = k;
  const Vec3 xs{xl[perm[0]], xl[perm[1]], xl[perm[2]]};

  const detail::PrincipalReturn pr = detail::return_principal(xs, el, mc);
  const Mat4 C = elastic_matrix(el);

  Result res;
  res.region = pr.region;
  res.principal = pr.y;
  if (pr.region == Region::elastic)
  {
    // Exactly the trial and the elastic matrix, not their round trip through
    // the eigen-decomposition.
    res.stress = u;
    res.tangent = C;
    return res;
  }

  Vec3 yl{}, el_{};
  Mat3 Jl{};
  for (int i = 0; i < 3; ++i)
  {
    yl[perm[i]] = pr.y[i];
    el_[perm[i]] = pr.dep[i];
    for (int j = 0; j < 3; ++j)
      Jl[perm[i]][perm[j]] = pr.J[i][j];
  }

  // Half the in-plane principal difference of the result. y_a - y_b =
  // (x_a - x_b) - 2 mu (dep_a - dep_b) (the lambda tr term is the same on
  // both): accurate even when x_a - x_b is small. Pinned to zero when the
  // region ties the two in-plane values.
  const int pa = pos[0], pb = pos[1];
  const bool tied = (pr.tie12 && std::min(pa, pb) == 0 && std::max(pa, pb) == 1)
                    || (pr.tie23 && std::min(pa, pb) == 1 && std::max(pa, pb) == 2)
                    || (pr.tie12 && pr.tie23);
  const double mu = el.mu();
  const double Rr = tied ? 0.0 : R - mu * (el_[0] - el_[1]);
  const double P = 0.5 * (yl[0] + yl[1]);

  res.multipliers = pr.multipliers;
  res.dlambda = 0;
  for (double m : pr.multipliers)
    res.dlambda += m;
  if (s2 == 0) // no shear in, none out: the principal values themselves
    res.stress = c2 > 0 ? Vec4{yl[0], yl[1], yl[2], 0} : Vec4{yl[1], yl[0], yl[2], 0};
  else
    res.stress = {P + Rr * c2, P - Rr * c2, yl[2], Rr * s2};
  // Plastic strain: principal values rotated back (gamma = 2 eps_xy).
  const double em = 0.5 * (el_[0] + el_[1]), eh = 0.5 * (el_[0] - el_[1]);
  res.plastic_strain = {em + eh * c2, em - eh * c2, el_[2], 2 * eh * s2};

  // d sigma / d trial (see the file header, step 4).
  const double rho = R > 0 ? Rr / R : 0.5 * (Jl[0][0] - Jl[0][1] - Jl[1][0] + Jl[1][1]);
  const Vec4 dxa{0.5 + 0.5 * c2, 0.5 - 0.5 * c2, 0, s2};
  const Vec4 dxb{0.5 - 0.5 * c2, 0.5 + 0.5 * c2, 0, -s2};
  const Vec4 dxz{0, 0, 1, 0};
  const std::array<Vec4, 3> dx{dxa, dxb, dxz};
  std::array<Vec4, 3> dy{};
  for (int i = 0; i < 3; ++i)
    for (int q = 0; q < 4; ++q)
    {
      double v = 0;
      for (int j = 0; j < 3; ++j)
        v += Jl[i][j] * dx[j][q];
      dy[i][q] = v;
    }
  // w = s2 dd - c2 ds, with dd = d(d)/du = (1/2, -1/2, 0, 0), ds = (0, 0, 0, 1):
  // d(cos 2theta) = s2 w / R, d(sin 2theta) = -c2 w / R.
  const Vec4 w{0.5 * s2, -0.5 * s2, 0, -c2};
  Mat4 dsig{};
  for (int q = 0; q < 4; ++q)
  {
    const double dP = 0.5 * (dy[0][q] + dy[1][q]);
    const double dRr = 0.5 * (dy[0][q] - dy[1][q]);
    dsig[0][q] = dP + c2 * dRr + rho * s2 * w[q];
    dsig[1][q] = dP - c2 * dRr - rho * s2 * w[q];
    dsig[2][q] = dy[2][q];
    dsig[3][q] = s2 * dRr - rho * c2 * w[q];
  }
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
    {
      double v = 0;
      for (int k = 0; k < 4; ++k)
        v += dsig[i][k] * C[k][j];
      res.tangent[i][j] = v;
    }
  return res;
}

Result update(const Vec4& sigma_n, const Vec4& d_eps, const Elastic& el,
              const MohrCoulomb& mc)
{
  check_finite(sigma_n, "stress");
  check_finite(d_eps, "strain increment");
  return return_map(trial_stress(sigma_n, d_eps, el), el, mc);
}

} // namespace hopper::plasticity
