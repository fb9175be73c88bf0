#include "wall_profile.h"
#include "analytic/silo_pressures.h"
#include "gather.h"
#include "results_writer.h"
#include "tags.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <tuple>

namespace hopper
{

std::vector<WallProfilePoint> wall_profile(HopperModel& model)
{
  const WallCells w = model.wall_cells();
  auto K = model.material().K_ratio()->x()->array();
  auto dofmap = model.cell_space()->dofmap();
  // Pack (x, y, part, length, pressure, shear, K) and gather on rank 0.
  constexpr int n = 7;
  std::vector<double> local;
  for (std::size_t i = 0; i < w.x.size(); ++i)
    local.insert(local.end(), {w.x[i], w.y[i], double(w.part[i]), w.length[i],
                               w.pressure[i], w.shear[i],
                               K[dofmap->cell_dofs(w.cell[i])[0]]});
  const std::vector<double> all = gather_on_root(model.mesh()->comm(), local);

  std::vector<WallProfilePoint> pts;
  std::vector<double> length;
  for (std::size_t i = 0; i + n <= all.size(); i += n)
  {
    pts.push_back({all[i] >= 0 ? 1 : -1, int(all[i + 2]), 0, all[i], all[i + 1],
                   all[i + 4], all[i + 5], all[i + 6]});
    length.push_back(all[i + 3]);
  }
  // Along each wall from the outlet: by height, accumulating facet lengths.
  std::vector<std::size_t> order(pts.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](auto a, auto b)
            { return std::tie(pts[a].side, pts[a].y) < std::tie(pts[b].side, pts[b].y); });
  std::vector<WallProfilePoint> sorted;
  double s = 0;
  int side = 0;
  for (std::size_t i : order)
  {
    if (pts[i].side != side)
    {
      side = pts[i].side;
      s = 0;
    }
    pts[i].s = s + length[i] / 2;
    s += length[i];
    sorted.push_back(pts[i]);
  }
  return sorted;
}

namespace
{
/// FE converging-wall pressure against EN 1991-4 (6.3, wedge) at the same
/// height, over the middle half of the converging wall.
std::optional<WallSummary::JanssenComparison>
compare_with_en1991(const std::vector<WallProfilePoint>& profile, const Geometry& g,
                    double gravity, double rho, double mu, double K, double p_vft)
{
  const analytic::HopperPressureProfile en = analytic::en1991_hopper_filling(
      analytic::ChannelShape::plane, g.half_angle_deg(), g.width, g.outlet_width, rho, gravity,
      mu, K, p_vft, 200);
  auto normal_at = [&](double h)
  {
    const auto& q = en.points; // ordered from the outlet up
    for (std::size_t i = 1; i < q.size(); ++i)
      if (h <= q[i].height)
      {
        const double t = (h - q[i - 1].height) / (q[i].height - q[i - 1].height);
        return (1 - t) * q[i - 1].normal + t * q[i].normal;
      }
    return q.back().normal;
  };
  double worst = 0, sum = 0;
  int count = 0;
  for (const auto& p : profile)
    if (p.part == WALL_CONVERGING and p.y > 0.25 * g.height_converging
        and p.y < 0.75 * g.height_converging)
    {
      const double ratio = p.sigma_n / normal_at(p.y);
      worst = std::max(worst, std::abs(ratio - 1));
      sum += ratio;
      ++count;
    }
  if (count == 0 or en.points.size() < 2)
    return std::nullopt;
  return WallSummary::JanssenComparison{sum / count, worst, count};
}
} // namespace

WallSummary write_wall_profile(MPI_Comm comm, const std::vector<WallProfilePoint>& profile,
                               const Geometry& g, double mu, double gravity,
                               double mean_density, const std::filesystem::path& dir)
{
  WallSummary w;
  if (dolfinx::MPI::rank(comm) != 0)
    return w;
  std::ostringstream csv;
  csv << "side,part,s_along_wall_m,x_m,y_m,sigma_n_Pa,tau_Pa,K,mobilised_friction\n";
  double K_sum = 0;
  int K_count = 0; // straight-wall cells in the Janssen window
  // The window: below one width from the top (the top layer is not in
  // Janssen's state) and half a width above the transition (the corner
  // disturbs the field).
  auto in_window = [&](const WallProfilePoint& p)
  {
    return p.part == WALL_STRAIGHT and p.y < g.height() - g.width
           and p.y > g.height_converging + 0.5 * g.width;
  };
  for (const auto& p : profile)
  {
    const double mobilised = p.sigma_n > 0 ? p.tau / p.sigma_n : 0.0;
    csv << p.side << "," << boundary_name(p.part) << "," << p.s << "," << p.x << ","
        << p.y << "," << p.sigma_n << "," << p.tau << "," << p.K << "," << mobilised
        << "\n";
    if (p.sigma_n > 0)
      w.K_range_wall = {std::min(w.K_range_wall[0], p.K), std::max(w.K_range_wall[1], p.K)};
    if (in_window(p))
    {
      K_sum += p.K;
      ++K_count;
    }
  }
  write_text(dir / "wall_profile.csv", csv.str());
  w.mean_density = mean_density;

  // Janssen with the FE's K and mean density; both walls frictional. No
  // straight-wall window (a short bin), no K of the FE's own: no curve.
  std::ostringstream jcsv;
  jcsv << "y_m,depth_m,sigma_v_Pa,p_h_Pa\n";
  if (K_count > 0)
  {
    const double K_fe = K_sum / K_count;
    w.K_straight_wall_mean = K_fe;
    if (mu > 0)
    {
      const analytic::JanssenSlot janssen(mean_density, gravity, g.width, mu, K_fe);
      for (int i = 0; i <= 100; ++i)
      {
        const double depth = g.height_straight * i / 100.0;
        jcsv << g.height() - depth << "," << depth << "," << janssen.vertical_stress(depth)
             << "," << janssen.wall_normal(depth) << "\n";
      }
      double worst = 0, sum = 0;
      int count = 0;
      for (const auto& p : profile)
        if (in_window(p))
        {
          const double ratio = p.sigma_n / janssen.wall_normal(g.height() - p.y);
          worst = std::max(worst, std::abs(ratio - 1));
          sum += ratio;
          ++count;
        }
      if (count > 0)
        w.janssen_straight_wall = WallSummary::JanssenComparison{sum / count, worst, count};
      w.en1991_converging_wall = compare_with_en1991(profile, g, gravity, mean_density, mu,
                                                     K_fe, janssen.vertical_stress(g.height_straight));
    }
  }
  for (const auto& p : profile)
    if (p.part == WALL_STRAIGHT and !(p.sigma_n > 0) and p.y < g.height() - g.width)
    {
      auto& r = w.straight_wall_separated;
      r = r ? std::array<double, 2>{std::min((*r)[0], p.y), std::max((*r)[1], p.y)}
            : std::array<double, 2>{p.y, p.y};
    }
  write_text(dir / "janssen.csv", jcsv.str());
  return w;
}

void to_json(nlohmann::json& j, const WallSummary& w)
{
  j = {{"K_range_wall", w.K_range_wall}, {"mean_density", w.mean_density}};
  if (w.K_straight_wall_mean)
    j["K_straight_wall_mean"] = *w.K_straight_wall_mean;
  if (const auto& c = w.janssen_straight_wall)
    j["janssen_straight_wall"] = {{"mean_ratio_fe_to_janssen", c->mean_ratio_fe_to_janssen},
                                  {"max_deviation", c->max_deviation},
                                  {"points", c->points}};
  if (const auto& c = w.en1991_converging_wall)
    j["en1991_converging_wall"] = {{"mean_ratio_fe_to_en1991", c->mean_ratio_fe_to_janssen},
                                   {"max_deviation", c->max_deviation},
                                   {"points", c->points},
                                   {"window", "middle half of the converging wall's height"}};
  if (const auto& r = w.straight_wall_separated)
    j["straight_wall_separated_m"] = {{"lowest", (*r)[0]}, {"highest", (*r)[1]}};
}

} // namespace hopper
