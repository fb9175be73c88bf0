// Convergence study of the limit-load benchmarks (limit_analysis.h): prints
// one table row per benchmark, degree and mesh level.
//   plasticity_bench [footing|cut|slope|slope_assoc|slope_static|all] [max_level] [-v|-q] [degree]
#include "plasticity/limit_analysis.h"

#include <dolfinx/common/log.h>
#include <petscsys.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

using namespace hopper::plasticity;

int main(int argc, char* argv[])
{
  PetscInitialize(&argc, &argv, nullptr, nullptr);
  loguru::g_stderr_verbosity = loguru::Verbosity_WARNING;
  const std::string which = argc > 1 ? argv[1] : "all";
  const int max_level = argc > 2 ? std::atoi(argv[2]) : 3;
  const bool verbose = argc > 3 and std::strcmp(argv[3], "-v") == 0;
  const int only = argc > 4 ? std::atoi(argv[4]) : 0; // 1 or 2: that degree only
  const double prandtl = 2 + M_PI;
  if (which == "footing" or which == "all")
  {
    std::printf("Prandtl footing, q_u/c = 2 + pi = %.4f\n", prandtl);
    std::printf("| P | level | cells | dofs | q/c | error | q/c at 80%% settlement | steps | Newton it (total, max/step) | time s |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for (int k : {1, 2})
    if (only == 0 or only == k)
      for (int n = 1; n <= max_level; ++n)
      {
        const FootingResult r = prandtl_footing(k, n, verbose);
        std::printf("| P%d | %d | %d | %d | %.4f | %+.2f %% | %.4f | %d | %d, %d | %.1f |\n", k, n,
                    r.cells, r.dofs, r.q_over_c, 100 * (r.q_over_c / prandtl - 1),
                    r.q_over_c_before, r.steps, r.newton_iterations, r.max_newton, r.seconds);
        std::printf("    last step residuals:");
        for (double x : r.residual_history)
          std::printf(" %.2e", x);
        std::printf("\n");
        std::fflush(stdout);
      }
  }
  auto collapse_table = [&](const char* title, double ref, auto&& run)
  {
    std::printf("%s, published %.3f\n", title, ref);
    std::printf("| P | level | value | bracket | error | solves (converged) | Newton it (total, max/step) | unclassified (false brackets) | time s |\n|---|---|---|---|---|---|---|---|---|\n");
    for (int k : {1, 2})
    if (only == 0 or only == k)
      for (int n = 1; n <= max_level; ++n)
      {
        CollapseResult r;
        try
        {
          r = run(k, n);
        }
        catch (const std::exception& e)
        {
          std::printf("| P%d | %d | failed: %s |\n", k, n, e.what());
          continue;
        }
        std::printf("| P%d | %d | %.4f | [%.4f, %.4f] | %+.2f %% | %d (%d) | %d, %d | %d (%d) | %.1f |\n", k,
                    n, r.value(), r.lo, r.hi, 100 * (r.value() / ref - 1), r.steps,
                    r.converged_steps, r.newton_iterations, r.max_newton_converged,
                    r.unclassified, r.false_brackets, r.seconds);
        if (verbose)
          for (const auto& l : r.log)
            std::printf("    %s\n", l.c_str());
        std::fflush(stdout);
      }
  };
  if (which == "cut" or which == "all")
    collapse_table("Vertical cut, gamma H_c / c", 3.78,
                   [&](int k, int n) { return vertical_cut(k, n, verbose); });
  if (which == "slope" or which == "all")
    collapse_table("Griffiths & Lane slope, F", 1.4,
                   [&](int k, int n) { return slope_factor_of_safety(k, n, verbose); });
  if (which == "slope_assoc")
    collapse_table("Griffiths & Lane slope, associated (psi = phi), F", 1.4,
                   [&](int k, int n) { return slope_factor_of_safety(k, n, verbose, true); });
  if (which == "slope_static" or which == "all")
  {
    std::printf("Griffiths & Lane slope, psi = phi, by the discrete static limit (cone program), "
                "published ~1.4\n| P | level | F | programs | interior-point it | time s |\n"
                "|---|---|---|---|---|---|\n");
    for (int k : {1, 2})
      if (only == 0 or only == k)
        for (int n = 1; n <= max_level; ++n)
        {
          try
          {
            const StrengthReductionResult r = slope_static_limit(k, n, verbose);
            std::printf("| P%d | %d | %.4f%s | %d | %d | %.1f |\n", k, n, r.F,
                        r.converged ? "" : " (not converged)", r.programs, r.iterations,
                        r.seconds);
          }
          catch (const std::exception& e)
          {
            std::printf("| P%d | %d | failed: %s |\n", k, n, e.what());
          }
          std::fflush(stdout);
        }
  }
  PetscFinalize();
  return 0;
}
