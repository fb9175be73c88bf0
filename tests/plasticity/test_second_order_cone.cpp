// Unit tests of the second-order cone algebra of the interior-point method
// (src/plasticity/second_order_cone.h): each property checked on random
// points of the cone's interior, against its definition.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "plasticity/second_order_cone.h"

using namespace hopper::plasticity::soc;

namespace
{
/// A random point inside the cone: |u1| up to 0.999 u0, u0 over 4 decades.
Vec random_interior(std::mt19937& rng)
{
  std::uniform_real_distribution<double> U(0, 1), A(0, 2 * M_PI);
  const double u0 = std::pow(10.0, 4 * U(rng) - 2), r = 0.999 * U(rng) * u0, a = A(rng);
  return {u0, r * std::cos(a), r * std::sin(a)};
}

Vec random_vector(std::mt19937& rng)
{
  std::normal_distribution<double> N(0, 1);
  return {N(rng), N(rng), N(rng)};
}

double max_abs_difference(const Vec& a, const Vec& b)
{
  return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
}

double norm(const Vec& a) { return std::sqrt(dot(a, a)); }
} // namespace

TEST(SecondOrderCone, InverseProductSolvesTheJordanProduct)
{
  std::mt19937 rng(1);
  for (int i = 0; i < 1000; ++i)
  {
    const Vec l = random_interior(rng), r = random_vector(rng);
    const Vec x = inverse_product(l, r);
    EXPECT_LT(max_abs_difference(product(l, x), r), 1e-8 * norm(r) * (1 + norm(x) * norm(l)));
  }
}

// W z = W^-1 s (the scaled point lambda), W symmetric: W^2 z = s; and the
// matrices W^2, W^-2 are what times() applies twice.
TEST(SecondOrderCone, NesterovToddScalingMapsZAndSToTheSamePoint)
{
  std::mt19937 rng(2);
  for (int i = 0; i < 1000; ++i)
  {
    const Vec s = random_interior(rng), z = random_interior(rng);
    const Scaling W = Scaling::of(s, z);
    const Vec lz = W.times(z), ls = W.times(s, true);
    EXPECT_LT(max_abs_difference(lz, ls), 1e-9 * norm(lz)) << "s.z " << dot(s, z);
    EXPECT_TRUE(interior(lz));
    // lambda o lambda = ... its first component is s.z (W symmetric).
    EXPECT_NEAR(dot(lz, lz), dot(s, z), 1e-9 * dot(s, z));
    // (|W| <= eta (2 w0^2 + 1), |W^-1| <= (2 w0^2 + 1) / eta)
    const double k = 2 * W.w[0] * W.w[0] + 1, e2 = W.eta * W.eta;
    const Vec x = random_vector(rng);
    EXPECT_LT(max_abs_difference(multiply(W.squared(), x), W.times(W.times(x))), 1e-12 * k * k * e2 * norm(x));
    EXPECT_LT(max_abs_difference(multiply(W.squared(true), x), W.times(W.times(x, true), true)),
              1e-12 * k * k / e2 * norm(x));
    EXPECT_LT(max_abs_difference(W.times(W.times(x), true), x), 1e-12 * k * k * norm(x));
  }
}

// The step to the boundary: u + alpha d on the cone's surface (or its apex)
// at alpha, inside just before it, and the ray inside for ever where it says
// infinity.
TEST(SecondOrderCone, MaxStepEndsOnTheBoundary)
{
  std::mt19937 rng(3);
  int finite = 0;
  for (int i = 0; i < 2000; ++i)
  {
    const Vec u = random_interior(rng);
    const Vec d = random_vector(rng);
    const double a = max_step(u, d);
    ASSERT_GT(a, 0);
    auto at = [&](double t) { return Vec{u[0] + t * d[0], u[1] + t * d[1], u[2] + t * d[2]}; };
    if (std::isinf(a))
    {
      EXPECT_TRUE(interior(at(1e6)) or jnorm2(at(1e6)) >= -1e-9 * dot(at(1e6), at(1e6)));
      continue;
    }
    ++finite;
    const Vec b = at(a);
    EXPECT_LT(std::abs(b[0] - std::hypot(b[1], b[2])), 1e-8 * (norm(u) + a * norm(d)));
    EXPECT_TRUE(interior(at(0.999 * a)));
    EXPECT_FALSE(interior(at(1.001 * a)));
  }
  EXPECT_GT(finite, 500);
  // Along the axis: never leaves; towards the apex: at the apex.
  EXPECT_TRUE(std::isinf(max_step({1, 0, 0}, {1, 0, 0})));
  EXPECT_NEAR(max_step({1, 0, 0}, {-1, 0, 0}), 1.0, 1e-15);
  EXPECT_NEAR(max_step({1, 0, 0}, {0, 1, 0}), 1.0, 1e-15);
}
