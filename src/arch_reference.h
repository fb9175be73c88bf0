// Arch theory beside the collapse analysis (docs/model.md section 15): the
// self-weight arch of Jenike (1964) over the outlet, with the strength and
// density the filling gave the powder there.
//
// A stable arch of span B carries sigma_1 = rho g B / H(alpha) at its
// abutments; it holds while sigma_1 <= sigma_c, the unconfined yield
// strength of the powder in it. With the Mohr-Coulomb locus of the FE
// (cohesion c, phi = atan m), sigma_c = 2 c cos(phi) / (1 - sin(phi)), so
// the widest outlet an arch spans is
//     B_arch = H(alpha) sigma_c / (rho g).
// The powder "in the arch" is the region over the outlet that is as high
// as half its width (cells with centroid |x - x_outlet| <= B/2, y <= B/2):
// c and rho are area-weighted means there. For a uniform cohesion
// (c1 = 0) this is the closed form the collapse analysis is checked
// against; for a history cohesion it is the same theory with the
// consolidation the FE computed (not Jenike's B_min, which assumes the
// flow consolidation of his radial stress field).
#pragma once

#include "case_config.h"
#include "hopper_model.h"

#include <nlohmann/json.hpp>

namespace hopper
{

struct ArchReference
{
  double region_height = 0;      // m: the region averaged over, y <= B/2
  double area = 0;               // m^2 (of the model: a half model's half)
  double cohesion = 0;           // Pa, area-weighted mean in the region
  double density = 0;            // kg/m^3, the same
  double friction_angle_deg = 0; // phi = atan m
  double sigma_c = 0;            // Pa, 2 c cos(phi) / (1 - sin(phi))
  double half_angle_deg = 0;
  double H = 0;                  // Jenike's plane-flow H(alpha) = 1 + alpha/180
  double B_arch = 0;             // m, H sigma_c / (rho g)
  /// The outlet width over the arch theory's: < 1 an arch is expected.
  double width_ratio = 0;

  /// Jenike's B_min with the MODEL's strength law instead of the shear
  /// tester's flow function: sigma_c = k (c0 + c1 s1), k = 2 cos(phi) /
  /// (1 - sin(phi)), crossed with s1 / ff (ff of this geometry), the density
  /// the filled one over the outlet (and the density law's at s1_crit). It
  /// separates what the FE does differently from what its strength law
  /// does: the shear tester's flow function and this one differ most at
  /// low s1, where arches form.
  struct OwnLaw
  {
    bool exists = false;
    std::string regime;       // analytic::CriticalPoint::regime
    double flow_factor = 0;
    double s1_crit = 0, sigma_c_crit = 0;
    double B_min = 0;              // with the filled density over the outlet
    double B_min_density_law = 0;  // with rho(s1_crit) of the density law
  } jenike_own_law;
};

/// Collective. The model's active powder cells in the region over the
/// outlet, as the filling left them.
ArchReference arch_over_outlet(const HopperModel& model, const Case& c);

nlohmann::json to_json(const ArchReference& a);

} // namespace hopper
