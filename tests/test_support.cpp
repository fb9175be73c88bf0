#include "test_support.h"
#include "tags.h"

#include <dolfinx/fem/assembler.h>
#include <dolfinx/mesh/generation.h>
#include <dolfinx/mesh/utils.h>
#include <xtensor/xview.hpp>

#include <algorithm>
#include <numeric>
#include <unistd.h>

namespace hopper::test
{
namespace fs = std::filesystem;

fs::path source(const std::string& relative)
{
  return fs::path(HOPPER_SOURCE_DIR) / relative;
}

fs::path scratch_dir(MPI_Comm comm, const std::string& name)
{
  // Per process (rank 0's pid): concurrent ctest jobs never share a directory.
  int rank;
  MPI_Comm_rank(comm, &rank);
  long pid = getpid();
  MPI_Bcast(&pid, 1, MPI_LONG, 0, comm);
  const fs::path dir = fs::temp_directory_path()
                       / ("hopper_test_" + name + "_" + std::to_string(pid));
  if (rank == 0)
  {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  MPI_Barrier(comm);
  return dir;
}

Case coarse_case1()
{
  Case c = read_case(source("cases/case1.toml"));
  c.mesh.size_bulk = 0.04;
  c.mesh.size_outlet = 0.01;
  c.mesh.size_transition = 0.01;
  c.solver.newton_rtol = 1e-11;
  return c;
}

Case coarse_plastic_case1(double c)
{
  Case cs = coarse_case1();
  cs.model.formulation = "plane_strain";
  cs.model.material = "mohr_coulomb";
  cs.walls.theta = 0;
  cs.filling.layers = 3;
  cs.material.c0 = c;
  cs.material.c1 = 0;
  cs.solver.newton_rtol = 1e-9; // case 1's (coarse_case1 tightens it for elastic tests)
  return cs;
}

fs::path hopper_msh(MPI_Comm comm, const Case& c, const std::string& name)
{
  const fs::path msh = scratch_dir(comm, "mesh_" + name) / (name + ".msh");
  generate_hopper_msh(comm, c.geometry, c.mesh, msh);
  return msh;
}

HopperMesh hopper_mesh(MPI_Comm comm, const Case& c, const std::string& name)
{
  return read_hopper_msh(comm, hopper_msh(comm, c, name), !c.geometry.full);
}

NewtonSettings newton(const Case& c)
{
  return {c.solver.newton_rtol, c.solver.newton_max_iterations};
}

FillingResult fill(HopperModel& model, LinearSolver& solver, const Case& c)
{
  return fill_hopper(model, solver, c.filling, c.material, c.walls, newton(c),
                     [](const LayerRecord&, bool) {});
}

OpeningResult open(HopperModel& model, LinearSolver& solver, const Case& c,
                   const CellGraph& graph)
{
  return open_outlet(model, solver, c.opening, c.material.m, c.material.nu,
                     c.model.plane_strain(), c.geometry, newton(c), graph,
                     [](const CascadeRecord&, bool) {});
}

HopperMesh rectangle_bin(MPI_Comm comm, double W, double H, std::size_t nx,
                         std::size_t ny)
{
  namespace dm = dolfinx::mesh;
  auto mesh = std::make_shared<dm::Mesh>(dm::create_rectangle(
      comm, {{{0.0, 0.0}, {W, H}}}, {nx, ny}, dm::CellType::triangle,
      dm::GhostMode::none));
  mesh->topology_mutable().create_entities(1);
  mesh->topology_mutable().create_connectivity(1, 2);
  std::vector<std::pair<std::int32_t, std::int32_t>> tagged;
  auto tag_side = [&](int value, auto&& on_side)
  {
    for (std::int32_t f : dm::locate_entities_boundary(*mesh, 1, on_side))
      tagged.emplace_back(f, value);
  };
  const double eps = 1e-10 * std::max(W, H);
  tag_side(OUTLET, [&](auto&& x) -> xt::xtensor<bool, 1>
           { return xt::abs(xt::row(x, 1)) < eps; });
  tag_side(TOP, [&](auto&& x) -> xt::xtensor<bool, 1>
           { return xt::abs(xt::row(x, 1) - H) < eps; });
  tag_side(SYMMETRY, [&](auto&& x) -> xt::xtensor<bool, 1>
           { return xt::abs(xt::row(x, 0)) < eps; });
  tag_side(WALL_STRAIGHT, [&](auto&& x) -> xt::xtensor<bool, 1>
           { return xt::abs(xt::row(x, 0) - W) < eps; });
  std::sort(tagged.begin(), tagged.end());
  std::vector<std::int32_t> idx, val;
  for (auto [f, v] : tagged)
  {
    idx.push_back(f);
    val.push_back(v);
  }
  auto tags = std::make_shared<dm::MeshTags<std::int32_t>>(mesh, 1, idx, val);
  return {mesh, tags, mesh->topology().index_map(2)->size_global()};
}

double assemble_global(const dolfinx::fem::Form<T>& M)
{
  const double local = dolfinx::fem::assemble_scalar(M);
  double global = 0;
  MPI_Allreduce(&local, &global, 1, MPI_DOUBLE, MPI_SUM, M.mesh()->comm());
  return global;
}

std::vector<std::pair<std::string, std::string>> direct_solver_options()
{
  return {{"ksp_type", "preonly"},
          {"pc_type", "lu"},
          {"pc_factor_mat_solver_type", "mumps"}};
}

CellStress cell_stress(HopperModel& model)
{
  model.update_stress();
  CellStress cs;
  cs.y = model.cell_heights();
  auto S = model.stress()->x()->array();
  auto dofmap = model.stress()->function_space()->dofmap();
  for (std::size_t c = 0; c < cs.y.size(); ++c)
  {
    const auto d = dofmap->cell_dofs(c)[0];
    cs.s_h.push_back(-S[4 * d]);
    cs.s_v.push_back(-S[4 * d + 3]);
  }
  return cs;
}

} // namespace hopper::test
