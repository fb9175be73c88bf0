// A run of the tool, as a story: mesh the hopper, fill it layer by layer
// with the outlet closed, open the outlet, decide what happened. Each stage
// returns a typed record; src/report.h turns the records into summary.json
// and the terminal report.
#pragma once

#include "arch_reference.h"
#include "case_config.h"
#include "filling.h"
#include "flow_consolidation.h"
#include "collapse.h"
#include "opening.h"
#include "wall_profile.h"

#include <filesystem>
#include <mpi.h>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace hopper
{

struct MeshSummary
{
  std::string file;       // the user's mesh, or "mesh.msh" (generated, in the results)
  std::int64_t cells = 0, vertices = 0, dofs = 0;
};

/// What Jenike's method says for the same case, quoted beside the FE answer
/// (src/analytic/ computes it; `hopper analytic` gives the whole report).
struct AnalyticQuote
{
  std::optional<std::string> error;      // the theory does not apply to this case
  std::optional<double> flow_factor;     // none without a radial stress field
  nlohmann::json mass_flow_limit_deg;    // the limits, as the analytic report has them
  std::string flow_pattern, flow_pattern_why;
  struct Fit
  {
    std::string name;                    // "with_intercept", "through_origin"
    std::string verdict_for_this_outlet, regime;
    std::optional<double> B_min;
  };
  std::vector<Fit> fits;
};

/// Timers of the run (max over ranks), in the order the phases happen.
struct Timing
{
  std::string phase;
  std::size_t calls = 0;
  double seconds = 0;
};

struct RunResult
{
  int mpi_ranks = 1;
  MeshSummary mesh;
  std::string linear_solver;
  AnalyticQuote analytic;
  FillingResult filling;
  FilledState filled;
  WallSummary wall;
  std::optional<OpeningResult> opening;  // the brittle cascade (none if disabled)
  std::optional<CollapseAnalysis> collapse; // [opening] model = "collapse"
  std::optional<ArchReference> arch;        // ... and arch theory beside it
  std::optional<FlowConsolidation> flow;    // [opening] consolidation = "flow"
  std::vector<Timing> timings;
  double peak_memory_max_rank_mb = 0, peak_memory_all_ranks_mb = 0;
  double seconds = 0;                    // the computation, without the pictures
};

/// Run `c` and write its results into `out` (created or replaced whole):
/// summary.json, XDMF, CSV and pictures. Throws InputError for bad input
/// (nothing kept), std::runtime_error if a solve fails (summary.json, marked
/// incomplete, says where, next to what was completed, in the hidden partial
/// directory the message names).
RunResult run_case(MPI_Comm comm, const Case& c, const std::filesystem::path& out);

} // namespace hopper
