#include "run_case.h"
#include "analytic_case.h"
#include "cascade.h"
#include "errors.h"
#include "hopper_mesh.h"
#include "hopper_model.h"
#include "powder_laws.h"
#include "report.h"
#include "results_writer.h"

#include <dolfinx/common/MPI.h>
#include <dolfinx/common/Timer.h>
#include <fmt/core.h>

#include <sstream>
#include <sys/resource.h>

namespace hopper
{
namespace fs = std::filesystem;

namespace
{
/// Jenike's answer for the same case, if the theory applies to it (not for
/// phi_w = 0 or phi_w >= delta, say): the FE run goes on without it.
AnalyticQuote analytic_reference(MPI_Comm comm, const Case& c, const fs::path& dir)
{
  dolfinx::common::Timer t("hopper: analytic");
  try
  {
    const nlohmann::json report = analytic_report(c, false);
    write_json(comm, report, dir / "analytic.json");
    return quote_analytic(report);
  }
  catch (const InputError& e)
  {
    if (dolfinx::MPI::rank(comm) == 0)
      fmt::print(stderr, "hopper: note: no analytical reference for this case: {}\n", e.what());
    AnalyticQuote none;
    none.error = e.what();
    return none;
  }
}

/// The user's own mesh, or the parametric wedge hopper meshed by gmsh.
HopperMesh mesh_hopper(MPI_Comm comm, const Case& c, const fs::path& dir, MeshSummary& summary)
{
  dolfinx::common::Timer t("hopper: mesh");
  const fs::path msh = c.mesh.file.value_or(dir / "mesh.msh");
  if (!c.mesh.file)
    generate_hopper_msh(comm, c.geometry, c.mesh, msh);
  HopperMesh hm = read_hopper_msh(comm, msh, !c.geometry.full);
  summary = {c.mesh.file ? msh.string() : "mesh.msh", hm.num_cells_global,
             hm.mesh->topology().index_map(0)->size_global(), 0};
  return hm;
}

/// The final state cell by cell (rank 0): final_state.csv, for the picture
/// of the fallen region. Density and cohesion are as filled (they do not
/// change at opening); fallen cells keep their last values.
void write_final_state(const HopperModel& model, const CellGraph& graph, const fs::path& file,
                       const CollapseAnalysis* collapse = nullptr)
{
  const std::vector<char> active = graph.gather_active(model);
  auto gathered = [&](const dolfinx::fem::Function<T>& f)
  {
    std::vector<double> local(model.mesh()->topology().index_map(2)->size_local());
    for (std::size_t i = 0; i < local.size(); ++i)
      local[i] = f.x()->array()[model.cell_space()->dofmap()->cell_dofs(i)[0]];
    return graph.gather(local);
  };
  const MaterialState& m = model.material();
  std::vector<std::vector<double>> fields
      = {gathered(*model.failure()), gathered(*m.s1_hist()), gathered(*m.rho()),
         gathered(*m.cohesion())};
  std::string header = "x0,y0,x1,y1,x2,y2,fallen,failure_indicator,s1_hist,rho,cohesion";
  if (model.plastic()) // the plastic zones (scripts/plot_plastic_zones.py)
  {
    fields.push_back(gathered(*model.plastic_strain()));
    fields.push_back(gathered(*model.yield_flag()));
    header += ",plastic_strain,yielding";
  }
  if (collapse and collapse->mechanism.found) // scripts/plot_mechanism.py
  {
    fields.push_back(graph.gather(collapse->mechanism.cell_magnitude));
    header += ",mechanism";
  }
  if (dolfinx::MPI::rank(model.mesh()->comm()) != 0)
    return;
  std::ostringstream out;
  out << header << "\n";
  const auto& cells = graph.cells();
  for (std::size_t c = 0; c < cells.size(); ++c)
  {
    for (double v : cells[c].vertices)
      out << v << ",";
    out << (active[c] ? 0 : 1);
    for (const auto& f : fields)
      out << "," << f[c];
    out << "\n";
  }
  write_text(file, out.str());
}

/// Peak resident memory: per rank (max) and the whole run (sum).
void measure_memory(MPI_Comm comm, RunResult& r)
{
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  const double mb = usage.ru_maxrss / 1024.0;
  MPI_Allreduce(&mb, &r.peak_memory_max_rank_mb, 1, MPI_DOUBLE, MPI_MAX, comm);
  MPI_Allreduce(&mb, &r.peak_memory_all_ranks_mb, 1, MPI_DOUBLE, MPI_SUM, comm);
}
} // namespace

RunResult run_case(MPI_Comm comm, const Case& c, const fs::path& out)
{
  Progress progress(comm, c);
  ResultsDirectory results(comm, out);
  RunResult run;
  run.mpi_ranks = dolfinx::MPI::size(comm);
  run.analytic = analytic_reference(comm, c, results.path());

  // A failed solve: summary.json says where (marked incomplete), next to
  // what was completed, in the hidden partial directory; the run fails.
  auto fail = [&](const SolveError& e, const std::string& kept)
  {
    run.timings = collect_timings(comm);
    const RunFailure failure{e.what(), e.where};
    write_json(comm, summary_json(c, run, &failure), results.path() / "summary.json");
    throw std::runtime_error(std::string(e.what()) + "; " + kept + " are in "
                             + results.path().string());
  };

  // 1. The mesh, the model, its linear solver and output. Bad input found
  // here (a bad mesh, a bad solver option) keeps nothing.
  HopperMesh hm;
  std::unique_ptr<HopperModel> model_owner;
  std::unique_ptr<LinearSolver> solver_owner;
  try
  {
    hm = mesh_hopper(comm, c, results.path(), run.mesh);
    dolfinx::common::Timer setup("hopper: setup");
    model_owner = std::make_unique<HopperModel>(hm, c);
    solver_owner = std::make_unique<LinearSolver>(comm, "hopper_", c.solver.petsc_options);
    if (c.opening.enabled and c.opening.flow_consolidation())
      flow_field(c); // refused now, not after the filling
  }
  catch (const InputError&)
  {
    results.discard();
    throw;
  }
  HopperModel& model = *model_owner;
  LinearSolver& solver = *solver_owner;
  FieldWriter fields(model, results.path() / "hopper.xdmf");
  run.mesh.dofs = model.num_dofs_global();
  run.linear_solver = solver.description();
  progress.header(c, run);
  const NewtonSettings newton{c.solver.newton_rtol, c.solver.newton_max_iterations};

  // 2. Filling, layer by layer, outlet closed.
  try
  {
    run.filling = fill_hopper(model, solver, c.filling, c.material, c.walls, newton,
                              [&](const LayerRecord& r, bool last)
                              {
                                run.filling.layers.push_back(r); // kept if a later one fails
                                if (last or r.layer % c.filling.output_every == 0)
                                  fields.write(model, r.layer);
                                progress.layer(r);
                              });
  }
  catch (const SolveError& e)
  {
    fail(e, "the completed layers");
  }
  warn_filling(comm, c, run.filling);

  // 3. The filled hopper: property ranges and wall pressures.
  run.filled = measure_filled_state(model, run.filling.reactions(), c.model.gravity);
  run.wall = write_wall_profile(comm, wall_profile(model), c.geometry, c.walls.mu(),
                                c.model.gravity, run.filled.mean_density, results.path());

  if (model.plastic() and !c.opening.enabled) // the plastic zones of the filled state
    write_final_state(model, CellGraph(model), results.path() / "final_state.csv");

  // 4. Opening as a collapse analysis: the gate goes; F by strength reduction.
  if (c.opening.enabled and c.opening.collapse())
  {
    if (c.opening.flow_consolidation())
    {
      PowderLaws laws(model, c.material, c.filling);
      run.flow = apply_flow_consolidation(model, laws, c);
    }
    run.arch = arch_over_outlet(model, c); // as filled (and consolidated): before the gate goes
    CollapseSettings settings;
    settings.associated = c.opening.flow_rule == "associated";
    settings.line_search = c.opening.line_search == "auto"
                               ? plasticity::line_search_for(settings.associated)
                           : c.opening.line_search == "residual" ? LineSearch::residual
                                                                 : LineSearch::directional;
    settings.criterion.max_iterations = c.opening.newton_max_iterations;
    settings.retry_stalled_steps = c.opening.retry_stalled_steps;
    settings.static_limit = c.opening.static_limit;
    settings.search_by_static_limit = c.opening.search_by_static_limit;
    settings.static_limit_bracket = c.opening.static_limit_bracket;
    settings.static_limit_overrules = c.opening.static_limit_overrules;
    settings.mass_flow_wall_fraction = c.opening.mass_flow_wall_fraction;
    settings.max_rounds = c.opening.max_rounds;
    settings.tearing = c.opening.tearing;
    settings.rest_continues = c.opening.rest_after_collapse == "continue";
    settings.apex_rounding = c.opening.apex_rounding;
    settings.emptied_fraction = c.opening.mass_flow_fallen_fraction;
    settings.marginal_factor = c.opening.marginal_factor;
    run.collapse = collapse_in_rounds(model, solver, newton, c.geometry, settings);
    model.update_stress();
    FieldWriter opening_fields(model, results.path() / "opening.xdmf");
    opening_fields.write(model, 0);
    if (run.collapse->mechanism_field)
      opening_fields.write_vector(*run.collapse->mechanism_field, 0);
    write_final_state(model, CellGraph(model), results.path() / "final_state.csv",
                      &*run.collapse);
  }
  // 4. Opening: the gate goes, failed cells fall, the verdict.
  else if (c.opening.enabled)
  {
    CellGraph graph(model);
    FieldWriter opening_fields(model, results.path() / "opening.xdmf");
    run.opening.emplace();
    try
    {
      run.opening = open_outlet(model, solver, c.opening, c.material.m, c.material.nu,
                                c.model.plane_strain(), c.geometry, newton,
                                graph,
                                [&](const CascadeRecord& r, bool last)
                                {
                                  run.opening->steps.push_back(r);
                                  if (last or r.step % c.opening.output_every == 0)
                                    opening_fields.write(model, r.step);
                                  progress.cascade_step(r);
                                });
    }
    catch (const SolveError& e)
    {
      fail(e, "the filled state and the completed cascade steps");
    }
    warn_opening(comm, c, *run.opening);
    write_final_state(model, graph, results.path() / "final_state.csv");
  }

  // 5. The report; the pictures read summary.json.
  run.timings = collect_timings(comm);
  measure_memory(comm, run);
  run.seconds = progress.elapsed();
  write_json(comm, summary_json(c, run), results.path() / "summary.json");
  if (c.output.plots and !draw_pictures(comm, "plot_run.py", results.path())
      and dolfinx::MPI::rank(comm) == 0)
    fmt::print(stderr, "hopper: warning: could not draw the pictures (scripts/plot_run.py "
                       "with /usr/bin/python3 and matplotlib)\n");
  results.commit();
  if (!c.output.quiet)
    print_report(comm, run, out, progress.elapsed());
  return run;
}

} // namespace hopper
