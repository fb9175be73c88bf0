#include "mechanism.h"

#include "tags.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace hopper
{

Mechanism describe_mechanism(const HopperModel& model, const CellGraph& graph,
                             const dolfinx::fem::Function<T>& du, const Geometry& g,
                             double mass_flow_wall_fraction)
{
  Mechanism m;
  // Cell means of the increment (both components), this rank's cells.
  auto V = du.function_space();
  const int bs = V->dofmap()->bs();
  const std::int32_t n = model.mesh()->topology().index_map(2)->size_local();
  std::vector<double> ux(n, 0.0), uy(n, 0.0);
  auto a = du.x()->array();
  for (std::int32_t c = 0; c < n; ++c)
  {
    auto dofs = V->dofmap()->cell_dofs(c);
    for (std::int32_t d : dofs)
    {
      ux[c] += a[bs * d];
      uy[c] += a[bs * d + 1];
    }
    ux[c] /= dofs.size();
    uy[c] /= dofs.size();
  }
  const std::vector<double> gx = graph.gather(ux), gy = graph.gather(uy);
  const std::vector<char> active = graph.gather_active(model);
  // Rank 0 decides; the numbers are broadcast.
  std::array<double, 8> r{};
  if (dolfinx::MPI::rank(model.mesh()->comm()) == 0)
  {
    const auto& cells = graph.cells();
    double umax = 0, area = 0;
    for (std::size_t c = 0; c < cells.size(); ++c)
      if (active[c])
      {
        umax = std::max(umax, std::hypot(gx[c], gy[c]));
        area += cells[c].area;
      }
    // The converging wall's tangent (right wall; mirrored on the left).
    const double run = 0.5 * (g.width - g.outlet_width), rise = g.height_converging;
    const double len = std::hypot(run, rise);
    const double threshold = m.moving_threshold * umax;
    double moving_area = 0, height = 0, x_min = INFINITY, x_max = -INFINITY;
    int conv = 0, conv_slip = 0, straight = 0, straight_slip = 0;
    bool top = false;
    for (std::size_t c = 0; c < cells.size(); ++c)
    {
      if (!active[c])
        continue;
      const auto& cell = cells[c];
      const bool moving = umax > 0 and std::hypot(gx[c], gy[c]) >= threshold;
      if (cell.touches & (1u << WALL_CONVERGING))
      {
        const double tx = (cell.wall_left ? -run : run) / len, ty = rise / len;
        ++conv;
        conv_slip += moving and std::abs(gx[c] * tx + gy[c] * ty) >= threshold;
      }
      if (cell.touches & (1u << WALL_STRAIGHT))
      {
        ++straight;
        straight_slip += moving and std::abs(gy[c]) >= threshold;
      }
      if (!moving)
        continue;
      moving_area += cell.area;
      height = std::max(height, cell.y);
      top = top or (cell.touches & (1u << TOP));
      if (cell.y <= 0.25 * g.outlet_width)
      {
        x_min = std::min(x_min, cell.x);
        x_max = std::max(x_max, cell.x);
      }
    }
    const double width = !std::isfinite(x_max) ? 0.0
                         : g.full            ? x_max - x_min
                                             : 2 * x_max;
    r = {umax,
         moving_area / std::max(area, 1e-300),
         top ? 1.0 : 0.0,
         conv ? double(conv_slip) / conv : 0.0,
         straight ? double(straight_slip) / straight : 0.0,
         height,
         width,
         1.0};
  }
  MPI_Bcast(r.data(), r.size(), MPI_DOUBLE, 0, model.mesh()->comm());
  m.found = r[0] > 0;
  m.cell_magnitude.resize(n);
  for (std::int32_t c = 0; c < n; ++c)
    m.cell_magnitude[c] = m.found ? std::hypot(ux[c], uy[c]) / r[0] : 0.0;
  m.max_increment = r[0];
  m.moving_area_fraction = r[1];
  m.reaches_top = r[2] > 0.5;
  m.converging_wall_slip = r[3];
  m.straight_wall_slip = r[4];
  m.height = r[5];
  m.width_at_outlet = r[6];
  if (!m.found)
  {
    m.pattern = "none";
    m.why = "no increment beyond the last equilibrium was recorded";
  }
  else if (m.reaches_top and m.converging_wall_slip >= mass_flow_wall_fraction)
  {
    m.pattern = "mass flow";
    m.why = fmt::format("the mechanism reaches the top surface ({:.0f} % of the powder moves) "
                        "and {:.0f} % of the converging wall slips",
                        100 * m.moving_area_fraction, 100 * m.converging_wall_slip);
  }
  else if (m.reaches_top)
  {
    m.pattern = "funnel flow";
    m.why = fmt::format("the mechanism reaches the top surface ({:.0f} % of the powder moves), "
                        "but only {:.0f} % of the converging wall slips: a channel moves, the "
                        "powder at the walls stays",
                        100 * m.moving_area_fraction, 100 * m.converging_wall_slip);
  }
  else
  {
    m.pattern = "local";
    m.why = fmt::format("the mechanism stays over the outlet: a dome {:.0f} mm high, {:.0f} mm "
                        "wide at the outlet ({:.1f} % of the powder moves, {:.0f} % of the "
                        "converging wall slips)",
                        1e3 * m.height, 1e3 * m.width_at_outlet, 100 * m.moving_area_fraction,
                        100 * m.converging_wall_slip);
  }
  return m;
}

nlohmann::json to_json(const Mechanism& m)
{
  return {{"pattern", m.pattern},
          {"why", m.why},
          {"max_increment", m.max_increment},
          {"moving_threshold", m.moving_threshold},
          {"moving_area_fraction", m.moving_area_fraction},
          {"reaches_top", m.reaches_top},
          {"converging_wall_slip_fraction", m.converging_wall_slip},
          {"straight_wall_slip_fraction", m.straight_wall_slip},
          {"height", m.height},
          {"width_at_outlet", m.width_at_outlet}};
}

} // namespace hopper
