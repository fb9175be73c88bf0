// The algebra of the three-dimensional second-order (Lorentz) cone
//   Q = {u = (u0, u1, u2) : u0 >= sqrt(u1^2 + u2^2)}
// that a primal-dual interior-point method for a cone program needs
// (static_limit.h): the Jordan product, its inverse, the Nesterov-Todd
// scaling and the longest step inside the cone. Plain C++, no DOLFINx, so it
// is tested on its own (tests/plasticity/test_second_order_cone.cpp).
//
// Notation as in the CVXOPT documentation (L. Vandenberghe, "The CVXOPT
// linear and quadratic cone program solvers", 2010): J = diag(1, -1, -1),
// e = (1, 0, 0) the identity of the Jordan product u o v = (u.v, u0 v1 + v0 u1).
#pragma once

#include <array>
#include <cmath>
#include <limits>

namespace hopper::plasticity::soc
{
using Vec = std::array<double, 3>;
using Mat = std::array<std::array<double, 3>, 3>;

inline double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
/// u' J u = u0^2 - |u1|^2: positive inside the cone. (As (u0 - |u1|)(u0 +
/// |u1|), which keeps its digits near the cone's surface, where the
/// interior point ends.)
inline double jnorm2(const Vec& u)
{
  const double r = std::hypot(u[1], u[2]);
  return (u[0] - r) * (u[0] + r);
}
inline bool interior(const Vec& u) { return u[0] > 0 and jnorm2(u) > 0; }

/// u o v.
inline Vec product(const Vec& u, const Vec& v)
{
  return {dot(u, v), u[0] * v[1] + v[0] * u[1], u[0] * v[2] + v[0] * u[2]};
}

/// x with lambda o x = r (lambda inside the cone).
inline Vec inverse_product(const Vec& lambda, const Vec& r)
{
  const double det = jnorm2(lambda);
  const double x0 = (lambda[0] * r[0] - lambda[1] * r[1] - lambda[2] * r[2]) / det;
  return {x0, (r[1] - x0 * lambda[1]) / lambda[0], (r[2] - x0 * lambda[2]) / lambda[0]};
}

inline Vec multiply(const Mat& A, const Vec& x)
{
  Vec y{};
  for (int i = 0; i < 3; ++i)
    y[i] = A[i][0] * x[0] + A[i][1] * x[1] + A[i][2] * x[2];
  return y;
}

/// The Nesterov-Todd scaling of a pair s, z inside the cone: the symmetric
/// W = eta H(w) with W z = W^-1 s (= lambda, the scaled point), where
/// H(w) = [w0, w1'; w1, I + w1 w1'/(1 + w0)] for w' J w = 1, so that
/// H(w)^2 = 2 w w' - J and H(w)^-1 = H(J w).
struct Scaling
{
  Vec w{1, 0, 0};
  double eta = 1;

  static Scaling of(const Vec& s, const Vec& z)
  {
    const double ns = std::sqrt(jnorm2(s)), nz = std::sqrt(jnorm2(z));
    const Vec sb{s[0] / ns, s[1] / ns, s[2] / ns}, zb{z[0] / nz, z[1] / nz, z[2] / nz};
    const double gamma = std::sqrt(0.5 * (1 + dot(sb, zb)));
    Scaling W;
    W.w = {(sb[0] + zb[0]) / (2 * gamma), (sb[1] - zb[1]) / (2 * gamma),
           (sb[2] - zb[2]) / (2 * gamma)};
    W.eta = std::sqrt(ns / nz);
    return W;
  }
  /// W x (inverse: W^-1 x).
  Vec times(const Vec& x, bool inverse = false) const
  {
    const double sign = inverse ? -1 : 1;
    const double w1x1 = w[1] * x[1] + w[2] * x[2];
    const double a = w[0] * x[0] + sign * w1x1;
    const double b = sign * x[0] + w1x1 / (1 + w[0]);
    const double f = inverse ? 1 / eta : eta;
    return {f * a, f * (x[1] + b * w[1]), f * (x[2] + b * w[2])};
  }
  /// W^2 (inverse: W^-2) as a matrix: eta^(+-2) (2 v v' - J), v = w or J w.
  Mat squared(bool inverse = false) const
  {
    const Vec v = inverse ? Vec{w[0], -w[1], -w[2]} : w;
    const double f = inverse ? 1 / (eta * eta) : eta * eta;
    Mat M{};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        M[i][j] = f * (2 * v[i] * v[j] - (i == j ? (i == 0 ? 1.0 : -1.0) : 0.0));
    return M;
  }
};

/// The largest alpha >= 0 with u + alpha d in the closed cone (u inside it),
/// infinity where the whole ray stays inside.
inline double max_step(const Vec& u, const Vec& d)
{
  // q(alpha) = (u + alpha d)' J (u + alpha d) = a alpha^2 + b alpha + c, c > 0:
  // the ray leaves the cone at the first positive root (it cannot cross to
  // -Q without passing through the apex, a root).
  const double a = jnorm2(d);
  const double b = 2 * (u[0] * d[0] - u[1] * d[1] - u[2] * d[2]);
  const double c = jnorm2(u);
  constexpr double inf = std::numeric_limits<double>::infinity();
  double best = inf;
  auto consider = [&](double r)
  {
    if (r > 0 and r < best)
      best = r;
  };
  if (a == 0)
  {
    if (b < 0)
      consider(-c / b);
  }
  else
  {
    const double disc = b * b - 4 * a * c;
    if (disc >= 0)
    {
      const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
      if (q != 0)
      {
        consider(q / a);
        consider(c / q);
      }
    }
  }
  // (And the linear condition u0 + alpha d0 >= 0, which holds up to the
  // first root; checked for round-off.)
  if (d[0] < 0)
    best = std::min(best, -u[0] / d[0]);
  return best;
}

} // namespace hopper::plasticity::soc
