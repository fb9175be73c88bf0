#include "flow_consolidation.h"

#include "analytic/critical_outlet.h"
#include "errors.h"

#include <fmt/format.h>

#include <cmath>

namespace hopper
{

analytic::RadialFieldSolution flow_field(const Case& c)
{
  const double alpha = c.geometry.half_angle_deg();
  const double phi_w = c.walls.model_friction_angle_deg();
  auto refuse = [&](const std::string& why)
  {
    throw InputError(fmt::format("{}: [opening] consolidation = \"flow\": Jenike's radial "
                                 "stress field does not exist for delta {:g} deg, phi_w {:g} deg, "
                                 "half angle {:.2f} deg ({}); use consolidation = \"filling\"",
                                 c.file.string(), c.material.delta, phi_w, alpha, why));
  };
  analytic::RadialFieldSolution f;
  try
  {
    f = analytic::solve_radial_stress_field(analytic::ChannelShape::plane, c.material.delta,
                                            phi_w, alpha);
  }
  catch (const std::invalid_argument& e)
  {
    refuse(e.what());
  }
  if (!f.exists)
    refuse(f.reason);
  return f;
}

FlowConsolidation apply_flow_consolidation(HopperModel& model, PowderLaws& laws, const Case& c)
{
  FlowConsolidation fc;
  const Geometry& g = c.geometry;
  const double alpha = g.half_angle_deg();
  fc.field = flow_field(c);
  // The virtual apex of the wedge, below the outlet on the axis x = 0.
  const double tan_a = std::tan(alpha * M_PI / 180.0);
  const double y_apex = -0.5 * g.outlet_width / tan_a;
  const double sin_d = std::sin(c.material.delta * M_PI / 180.0);

  const auto& mesh = *model.mesh();
  const std::int32_t owned = mesh.topology().index_map(2)->size_local();
  const MaterialState& m = model.material();
  std::vector<std::int32_t> cells;
  std::vector<double> s1;
  std::array<double, 3> outlet = {0, 0, 0}; // area, area s1 flow, area s1 filling
  std::array<double, 4> range = {INFINITY, INFINITY, 0, 0}; // -min s1, -min c, max s1, max c
  for (std::int32_t cell : model.powder_cells())
  {
    const CellShape shape = cell_shape(mesh, cell);
    if (shape.y > g.height_converging)
      continue; // the straight section keeps the filling's history
    const double r = std::hypot(shape.x, shape.y - y_apex);
    const double theta = std::atan2(std::abs(shape.x), shape.y - y_apex) * 180.0 / M_PI;
    const double s = m.value(m.rho(), cell) * c.model.gravity * r
                     * analytic::interpolate_table(fc.field.theta_deg, fc.field.s, theta) * (1 + sin_d);
    cells.push_back(cell);
    s1.push_back(s);
    if (cell < owned and over_outlet(shape, g.outlet_width))
    {
      outlet[0] += shape.area;
      outlet[1] += shape.area * s;
      outlet[2] += shape.area * m.value(m.s1_hist(), cell);
    }
  }
  laws.set_consolidation(cells, s1);
  std::int64_t n = 0;
  for (std::size_t i = 0; i < cells.size(); ++i)
  {
    if (cells[i] >= owned)
      continue;
    ++n;
    const double coh = m.value(m.cohesion(), cells[i]);
    range = {std::min(range[0], s1[i]), std::min(range[1], coh), std::max(range[2], s1[i]),
             std::max(range[3], coh)};
  }
  MPI_Comm comm = mesh.comm();
  MPI_Allreduce(&n, &fc.cells, 1, MPI_INT64_T, MPI_SUM, comm);
  std::array<double, 4> mins = {-range[0], -range[1], range[2], range[3]};
  MPI_Allreduce(MPI_IN_PLACE, mins.data(), 4, MPI_DOUBLE, MPI_MAX, comm);
  MPI_Allreduce(MPI_IN_PLACE, outlet.data(), 3, MPI_DOUBLE, MPI_SUM, comm);
  fc.s1_min = -mins[0];
  fc.cohesion_min = -mins[1];
  fc.s1_max = mins[2];
  fc.cohesion_max = mins[3];
  if (outlet[0] > 0)
  {
    fc.s1_outlet_flow = outlet[1] / outlet[0];
    fc.s1_outlet_filling = outlet[2] / outlet[0];
  }
  return fc;
}

nlohmann::json to_json(const FlowConsolidation& f)
{
  return {{"method", "s1 = rho g r s(theta) (1 + sin delta) in the converging section "
                     "(Jenike's plane radial stress field, r from the virtual apex, rho the "
                     "filled density); the straight section keeps the filling's history"},
          {"delta_deg", f.field.delta_deg},
          {"phi_w_deg", f.field.phi_w_deg},
          {"half_angle_deg", f.field.half_angle_deg},
          {"s_axis", f.field.s_axis},
          {"s_wall", f.field.s_wall},
          {"cells", f.cells},
          {"s1_range", {f.s1_min, f.s1_max}},
          {"cohesion_range", {f.cohesion_min, f.cohesion_max}},
          {"s1_outlet_mean_flow", f.s1_outlet_flow},
          {"s1_outlet_mean_filling", f.s1_outlet_filling}};
}

} // namespace hopper
