// The directional line search of Newton (newton_solver.h) on one-dimensional
// slopes whose zero is known: the energy E(alpha) along a step, with
// g(alpha) = dE/dalpha, as Newton sees it (g(0) = du . F(u) > 0).
#include "newton_solver.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

using namespace hopper;

namespace
{
/// A trial function for g(alpha) = g0 (1 - alpha / alpha_star): a quadratic
/// energy whose minimum along the step is at alpha_star. ||F|| is |g|.
struct LinearSlope
{
  double g0, alpha_star;
  std::vector<double> tried;
  std::pair<double, double> operator()(double alpha)
  {
    tried.push_back(alpha);
    const double g = g0 * (1 - alpha / alpha_star);
    return {std::abs(g), g};
  }
};
} // namespace

TEST(DirectionalLineSearch, TheFullStepIsTakenWhereItIsTheMinimum)
{
  LinearSlope f{2.0, 1.0};
  const LineSearchStep s = directional_line_search(f.g0, std::ref(f), 8);
  EXPECT_EQ(s.alpha, 1.0);
  EXPECT_EQ(f.tried.size(), 1u);
}

TEST(DirectionalLineSearch, ASoftDirectionIsFollowedBeyondTheNewtonStep)
{
  // A mechanism direction: the tangent is too stiff along it by 5x, so the
  // energy falls until alpha = 5. Backtracking on ||F|| could only shorten.
  LinearSlope f{1.0, 5.0};
  const LineSearchStep s = directional_line_search(f.g0, std::ref(f), 8);
  EXPECT_GT(s.alpha, 1.0);
  EXPECT_LE(std::abs(1 - s.alpha / 5.0), 0.5); // |g| <= g0 / 2
  EXPECT_LE(s.norm, 0.5 * f.g0);
}

TEST(DirectionalLineSearch, AnOvershootIsCutBackByRegulaFalsi)
{
  LinearSlope f{1.0, 0.3};
  const LineSearchStep s = directional_line_search(f.g0, std::ref(f), 8);
  // Linear g: regula falsi lands on the zero from the first bracket.
  EXPECT_NEAR(s.alpha, 0.3, 1e-12);
  EXPECT_EQ(f.tried.size(), 2u);
}

TEST(DirectionalLineSearch, AStepBeyondWhatCanBeEvaluatedIsHalved)
{
  // NaN beyond alpha = 0.4 (a trial stress that cannot be returned), zero
  // of the slope at 0.35.
  std::vector<double> tried;
  auto f = [&](double alpha) -> std::pair<double, double>
  {
    tried.push_back(alpha);
    if (alpha > 0.4)
      return {NAN, NAN};
    const double g = 1 - alpha / 0.35;
    return {std::abs(g), g};
  };
  const LineSearchStep s = directional_line_search(1.0, f, 8);
  ASSERT_TRUE(std::isfinite(s.alpha));
  EXPECT_LE(s.alpha, 0.4);
  EXPECT_LE(s.norm, 0.5);
  EXPECT_EQ(tried[0], 1.0);
  EXPECT_EQ(tried[1], 0.5);
}

TEST(DirectionalLineSearch, NotADescentDirectionIsRefusedWithoutATrial)
{
  LinearSlope f{-1.0, 1.0};
  const LineSearchStep s = directional_line_search(f.g0, std::ref(f), 8);
  EXPECT_TRUE(std::isnan(s.alpha));
  EXPECT_TRUE(f.tried.empty());
}

TEST(DirectionalLineSearch, ASlopeThatNeverFallsKeepsTheNewtonStep)
{
  // Energy unbounded below along the step (beyond a limit load): the search
  // extrapolates up to alpha = 16 and, finding no smaller slope, keeps the
  // first, the Newton step; it does not jump 16 steps ahead on no evidence.
  // An iterate beyond a limit load still runs away, one step at a time.
  std::vector<double> tried;
  auto f = [&](double alpha) -> std::pair<double, double>
  {
    tried.push_back(alpha);
    return {1.0, 1.0};
  };
  const LineSearchStep s = directional_line_search(1.0, f, 8);
  EXPECT_EQ(s.alpha, 1.0);
  EXPECT_EQ(tried.front(), 1.0);
  EXPECT_EQ(*std::max_element(tried.begin(), tried.end()), 16.0);
  EXPECT_EQ(tried.back(), 1.0); // u is left at the step taken
}
