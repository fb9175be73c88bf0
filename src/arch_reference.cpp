#include "arch_reference.h"

#include "analytic/critical_outlet.h"
#include "analytic/radial_stress_field.h"

#include <cmath>

namespace hopper
{

ArchReference arch_over_outlet(const HopperModel& model, const Case& c)
{
  ArchReference a;
  const double B = c.geometry.outlet_width;
  a.region_height = 0.5 * B;
  const auto& mesh = *model.mesh();
  const std::int32_t owned = mesh.topology().index_map(2)->size_local();
  const MaterialState& m = model.material();
  std::array<double, 3> sum = {0, 0, 0}; // area, area c, area rho
  for (std::int32_t cell : model.powder_cells())
  {
    const CellShape shape = cell_shape(mesh, cell);
    if (cell >= owned or !over_outlet(shape, B))
      continue;
    sum[0] += shape.area;
    sum[1] += shape.area * m.value(m.cohesion(), cell);
    sum[2] += shape.area * m.value(m.rho(), cell);
  }
  MPI_Allreduce(MPI_IN_PLACE, sum.data(), 3, MPI_DOUBLE, MPI_SUM, mesh.comm());
  a.area = sum[0];
  if (!(a.area > 0))
    return a; // no powder over the outlet: no arch to speak of
  a.cohesion = sum[1] / a.area;
  a.density = sum[2] / a.area;
  // The unconfined yield strength of the Mohr-Coulomb locus: sigma_c = k c.
  const double phi = std::atan(c.material.m);
  const double k = 2 * std::cos(phi) / (1 - std::sin(phi));
  a.friction_angle_deg = phi * 180.0 / M_PI;
  a.sigma_c = k * a.cohesion;
  a.half_angle_deg = c.geometry.half_angle_deg();
  a.H = analytic::arching_function_H(analytic::ChannelShape::plane, a.half_angle_deg);
  a.B_arch = a.H * a.sigma_c / (a.density * c.model.gravity);
  a.width_ratio = B / a.B_arch;

  // Jenike with the model's own flow function, sigma_c = k (c0 + c1 s1).
  const double phi_w = c.walls.model_friction_angle_deg();
  try
  {
    ArchReference::OwnLaw& j = a.jenike_own_law;
    j.flow_factor = analytic::flow_factor(analytic::ChannelShape::plane, c.material.delta, phi_w,
                                          a.half_angle_deg);
    analytic::LineFit law;
    law.slope = k * c.material.c1;
    law.intercept = k * c.material.c0;
    const analytic::DensityLaw rho{c.material.density_a, c.material.density_b, c.material.rho0,
                                   c.material.s_min};
    const analytic::CriticalPoint cp
        = analytic::critical_point(law, j.flow_factor, a.H, rho, c.model.gravity);
    j.regime = cp.regime;
    j.exists = cp.exists;
    if (cp.exists)
    {
      j.s1_crit = cp.s1_crit;
      j.sigma_c_crit = cp.sigma_c_crit;
      j.B_min = cp.sigma_c_crit * a.H / (a.density * c.model.gravity);
      j.B_min_density_law = cp.b_min;
    }
  }
  catch (const std::exception& e) // no radial field for this geometry
  {
    a.jenike_own_law.regime = e.what();
  }
  return a;
}

nlohmann::json to_json(const ArchReference& a)
{
  return {{"method", "Jenike's self-weight arch B_arch = H(alpha) sigma_c / (rho g), "
                     "sigma_c = 2 c cos(phi) / (1 - sin(phi)), c and rho the filled state's "
                     "area means over the outlet (|x| <= B/2, y <= B/2)"},
          {"B_arch", a.B_arch},
          {"outlet_over_B_arch", a.width_ratio},
          {"H", a.H},
          {"half_angle_deg", a.half_angle_deg},
          {"sigma_c", a.sigma_c},
          {"cohesion", a.cohesion},
          {"density", a.density},
          {"friction_angle_deg", a.friction_angle_deg},
          {"region_height", a.region_height},
          {"region_area", a.area},
          {"jenike_with_the_model_strength_law",
           {{"method", "Jenike's critical point with sigma_c = 2 cos(phi) / (1 - sin(phi)) "
                       "(c0 + c1 s1), the model's law, and ff of this geometry"},
            {"regime", a.jenike_own_law.regime},
            {"flow_factor", a.jenike_own_law.flow_factor},
            {"s1_crit", a.jenike_own_law.s1_crit},
            {"sigma_c_crit", a.jenike_own_law.sigma_c_crit},
            {"B_min", a.jenike_own_law.exists ? nlohmann::json(a.jenike_own_law.B_min)
                                              : nlohmann::json()},
            {"B_min_density_law", a.jenike_own_law.exists
                                      ? nlohmann::json(a.jenike_own_law.B_min_density_law)
                                      : nlohmann::json()}}}};
}

} // namespace hopper
