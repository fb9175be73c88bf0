// Mohr-Coulomb elastoplasticity with a tension cut-off: the stress update of
// one material point (plane strain, or any state whose zz axis is principal).
// Plain C++20, no DOLFINx: the FE code calls it per quadrature point (or cell)
// and keeps the state (stress, plastic strain) itself.
//
// SIGN CONVENTION: TENSION POSITIVE (as in the FE code). Compressive stresses
// are negative. Principal stresses are sorted s1 >= s2 >= s3, so s1 is the
// most tensile (least compressive) and s3 the most compressive one.
//
// Model (small strain, rate independent, perfectly plastic):
//   elasticity   isotropic, E and nu (Lame lambda, shear modulus mu);
//   yield        f = (s1 - s3) + (s1 + s3) sin(phi) - 2 c cos(phi) <= 0
//                  (docs/model.md section 10: R - s_m sin(phi) - c cos(phi) <= 0 with the
//                   compression-positive mean s_m; the same locus times 2);
//   cut-off      f_t = s1 - t <= 0 (Rankine), 0 <= t <= c cot(phi);
//   flow         MC potential g = (s1 - s3) + (s1 + s3) sin(psi), 0 <= psi <= phi
//                (psi = phi: associated); the cut-off flows associatively
//                (g_t = f_t).
// With t = c cot(phi) (the default) the cut-off plane touches the MC cone only
// at its apex: it removes no stress state, it only supplies flow directions
// at the apex (see return_map below and the notes in mohr_coulomb.cpp).
//
// Component ordering, used for every 4-vector and 4x4 matrix here:
//   stress  (sigma_xx, sigma_yy, sigma_zz, sigma_xy)   tensor components
//   strain  (eps_xx,   eps_yy,   eps_zz,   gamma_xy)   gamma_xy = 2 eps_xy
// Plane strain is eps_zz = 0 in the strain the caller builds (its increment
// enters trial_stress); sigma_zz is then a computed, principal stress.
//
// References
//   [dSN] E.A. de Souza Neto, D. Peric, D.R.J. Owen, Computational Methods for
//         Plasticity, Wiley 2008: ch. 8 sect. 8.2 (Mohr-Coulomb, implicit
//         return mapping in principal stresses: main plane, left/right edge,
//         apex; plane-strain implementation) and appendix A (derivatives of
//         isotropic tensor functions, 2-D case).
//   [CDA] J. Clausen, L. Damkilde, L. Andersen, Efficient return algorithms
//         for associated plasticity with multiple yield planes, IJNME 66
//         (2006); An efficient return algorithm for non-associated plasticity
//         with linear yield criteria in principal stress space, Computers &
//         Structures 85 (2007).
#pragma once

#include <array>
#include <optional>
#include <string_view>
#include <vector>

namespace hopper::plasticity
{

using Vec3 = std::array<double, 3>;
using Mat3 = std::array<std::array<double, 3>, 3>;
using Vec4 = std::array<double, 4>;
using Mat4 = std::array<std::array<double, 4>, 4>; // m[row][col]

/// Isotropic linear elasticity.
struct Elastic
{
  double E = 0;   // Young's modulus, > 0
  double nu = 0;  // Poisson's ratio, -1 < nu < 0.5
  double lambda() const { return E * nu / ((1 + nu) * (1 - 2 * nu)); }
  double mu() const { return E / (2 * (1 + nu)); }
  /// Throws std::invalid_argument for a non-physical pair.
  void validate() const;
};

/// Mohr-Coulomb with a tension cut-off. Angles in radians.
struct MohrCoulomb
{
  double c = 0;    // cohesion, >= 0
  double phi = 0;  // friction angle, 0 <= phi < pi/2
  double psi = 0;  // dilatancy angle, 0 <= psi <= phi
  /// Tensile strength t of the cut-off s1 <= t; nullopt: the apex c cot(phi)
  /// (for phi = 0 the apex is at infinity and there is then no cut-off).
  /// Must satisfy 0 <= t <= apex.
  std::optional<double> tensile_strength;
  /// Rounding of the apex, eps in [0, 1): 0 is the sharp surface above. For
  /// eps > 0, associated flow (psi = phi) and the cut-off at the apex, the
  /// surface is the hyperbolic one of Abbo & Sloan (1995) with the MC
  /// deviatoric section kept,
  ///   f = s_m sin(phi) + sqrt(R^2 + (eps c cos(phi))^2) - c cos(phi),
  ///   R = (s1 - s3)/2 + (s1 + s3 - 2 s2) sin(phi)/6  (f = MC/2 for eps = 0),
  /// smooth at its tip (1 - eps) c cot(phi) and within eps c cos(phi) of MC
  /// (less than 0.2 % of the shear strength where s_m <= 0, for eps 0.05).
  /// The apex is a vertex of the sharp surface, whose return has no
  /// stiffness; Newton near a limit load stalls where points pass through
  /// it (docs/numerics.md). Otherwise (psi < phi, a lower cut-off) eps is
  /// ignored.
  double apex_rounding = 0;
  /// Whether apex_rounding applies (see there).
  bool rounded() const;

  static MohrCoulomb from_degrees(double c, double phi_deg, double psi_deg,
                                  std::optional<double> t = std::nullopt);
  /// c cot(phi): the hydrostatic tension where the MC cone ends (+inf for
  /// phi = 0).
  double apex() const;
  /// The cut-off in force: tensile_strength, or the apex when unset.
  double tension() const;
  /// Throws std::invalid_argument for inconsistent parameters (includes
  /// psi > phi, which strength reduction can produce: cap psi yourself).
  void validate() const;
};

/// Which part of the yield surface the stress returned to (sorted principal
/// stresses s1 >= s2 >= s3, tension positive). "Left"/"right" follow [dSN]:
/// the left edge is where the main plane meets the plane of the ordering
/// s2 >= s1 >= s3 (s1 = s2, the triaxial-compression meridian), the right edge
/// where it meets that of s1 >= s3 >= s2 (s2 = s3, triaxial extension).
enum class Region
{
  elastic,
  mc_plane,           // main MC plane, one multiplier
  mc_left_edge,       // s1 = s2 on the MC surface
  mc_right_edge,      // s2 = s3 on the MC surface
  mc_apex,            // s1 = s2 = s3 = c cot(phi) (only reachable when t = apex)
  tension_plane,      // s1 = t
  tension_edge,       // s1 = s2 = t
  tension_apex,       // s1 = s2 = s3 = t (t < apex)
  mc_tension_edge,    // s1 = t on the main MC plane (the two planes' line)
  mc_tension_left_corner,  // s1 = s2 = t on the MC surface: (t, t, s3*)
  mc_tension_right_corner, // s1 = t, s2 = s3 on the MC surface: (t, s3*, s3*)
};
std::string_view to_string(Region r);

/// The six yield planes of the sorted sextant that the return may activate.
/// M is the main MC plane, M12 the MC plane of the ordering with s1 and s2
/// swapped (it meets M on the left edge), M23 that with s2 and s3 swapped
/// (right edge); T1, T2, T3 are the cut-off planes s1 = t, s2 = t, s3 = t.
enum Plane : int { M = 0, M12 = 1, M23 = 2, T1 = 3, T2 = 4, T3 = 5 };

struct Result
{
  Vec4 stress{};          // returned stress
  Mat4 tangent{};         // consistent tangent d stress / d strain (engineering shear columns)
  Vec4 plastic_strain{};  // plastic strain increment (engineering shear), = C^-1 (trial - stress)
  /// Plastic multiplier increments per plane (see Plane), with the flow
  /// vectors normalised as g above: dg/ds = (1 + sin psi, 0, -(1 - sin psi))
  /// for M, (1, 0, 0) for T1, etc. At a corner where more than three planes
  /// are active (the apex with t = apex, the left tension corner) the split
  /// between planes is not unique; one valid split is reported.
  std::array<double, 6> multipliers{};
  double dlambda = 0;     // sum of multipliers
  Region region = Region::elastic;
  Vec3 principal{};       // returned principal stresses, sorted s1 >= s2 >= s3
};

/// Plane-strain (4-component) elastic matrix: stress = C strain.
Mat4 elastic_matrix(const Elastic& el);
/// Elastic predictor: sigma_n + C d_eps.
Vec4 trial_stress(const Vec4& sigma_n, const Vec4& d_eps, const Elastic& el);

/// The return mapping. trial = sigma_n + C d_eps (trial_stress); the tangent
/// is d stress / d d_eps = (d stress / d trial) C. Throws std::invalid_argument
/// for invalid parameters or a non-finite trial stress.
Result return_map(const Vec4& trial, const Elastic& el, const MohrCoulomb& mc);
/// return_map(trial_stress(sigma_n, d_eps, el), el, mc).
Result update(const Vec4& sigma_n, const Vec4& d_eps, const Elastic& el,
              const MohrCoulomb& mc);

/// Principal stresses of (xx, yy, zz, xy), zz principal; sorted descending.
Vec3 principal_stresses(const Vec4& stress);

struct YieldValues
{
  double mohr_coulomb = 0;  // f of the sorted principal stresses (stress units)
  double tension = 0;       // s1 - t (-inf when there is no cut-off)
};
/// The two yield functions; > 0 is outside the elastic domain. For the
/// filled state's "largest excess" report.
YieldValues yield_values(const Vec4& stress, const MohrCoulomb& mc);

namespace detail
{
/// The return in sorted principal stresses (x1 >= x2 >= x3), exposed for the
/// tests. J = dy/dx (3x3), dep = plastic strain increment (principal).
/// tie12 / tie23: the region pins y1 = y2 / y2 = y3 (edges, corners, apex).
struct PrincipalReturn
{
  Vec3 y{};
  Mat3 J{};
  Vec3 dep{};
  std::array<double, 6> multipliers{};
  Region region = Region::elastic;
  bool tie12 = false;
  bool tie23 = false;
};
PrincipalReturn return_principal(const Vec3& x, const Elastic& el, const MohrCoulomb& mc);
/// The return on the rounded surface (MohrCoulomb::apex_rounding), which
/// return_principal calls where it applies.
PrincipalReturn return_principal_rounded(const Vec3& x, const Elastic& el,
                                         const MohrCoulomb& mc);
/// Every candidate region whose return is consistent (multipliers >= 0, the
/// result on the surface with the ordering kept), elastic included. The
/// regions partition principal stress space when this has exactly one entry
/// (up to coincident results on region boundaries) for every x: the tests
/// check that by sampling.
std::vector<PrincipalReturn> consistent_returns(const Vec3& x, const Elastic& el,
                                                const MohrCoulomb& mc);
} // namespace detail

} // namespace hopper::plasticity
