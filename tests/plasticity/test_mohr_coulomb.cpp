// Unit tests of the Mohr-Coulomb + tension cut-off return mapping
// (src/plasticity/mohr_coulomb.h). Tension positive throughout.
//
// Most tests build the trial stress backwards from a known answer: pick the
// returned principal stress y on the wanted part of the surface and positive
// multipliers dl_i of the planes active there; then x = y + D sum dl_i b_i is
// a trial whose exact return is y with those multipliers (the Kuhn-Tucker
// conditions hold by construction, and the return is unique). The principal
// values are then placed in a plane-strain stress with any of the three as
// sigma_zz and the in-plane pair rotated by theta.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "plasticity/mohr_coulomb.h"

using namespace hopper::plasticity;

namespace
{

constexpr double kPi = std::numbers::pi;

const Elastic kEl{1.0e7, 0.3}; // Pa

double deg(double d) { return d * kPi / 180; }

// --- small linear algebra (independent of the library) ------------------------

Vec3 D3(const Elastic& el, const Vec3& v)
{
  const double l = el.lambda(), m = el.mu(), tr = v[0] + v[1] + v[2];
  return {l * tr + 2 * m * v[0], l * tr + 2 * m * v[1], l * tr + 2 * m * v[2]};
}

Vec4 matvec(const Mat4& A, const Vec4& v)
{
  Vec4 r{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      r[i] += A[i][j] * v[j];
  return r;
}

Mat4 matmul(const Mat4& A, const Mat4& B)
{
  Mat4 r{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k)
        r[i][j] += A[i][k] * B[k][j];
  return r;
}

// Plane-strain compliance, closed form (inverse of the elastic matrix).
Vec4 compliance(const Elastic& el, const Vec4& s)
{
  const double E = el.E, nu = el.nu;
  return {(s[0] - nu * (s[1] + s[2])) / E, (s[1] - nu * (s[0] + s[2])) / E,
          (s[2] - nu * (s[0] + s[1])) / E, s[3] / el.mu()};
}

double maxabs(const Mat4& A)
{
  double m = 0;
  for (const auto& row : A)
    for (double v : row)
      m = std::max(m, std::abs(v));
  return m;
}

double maxabs4(const Vec4& v)
{
  double m = 0;
  for (double x : v)
    m = std::max(m, std::abs(x));
  return m;
}

// Principal values (sorted) placed in a 4-component stress: sorted index zz
// becomes sigma_zz, the other two the in-plane pair, the larger along
// (cos theta, sin theta).
Vec4 embed(const Vec3& s, int zz, double theta, bool engineering_shear = false)
{
  std::vector<double> in;
  for (int k = 0; k < 3; ++k)
    if (k != zz)
      in.push_back(s[k]);
  const double m = 0.5 * (in[0] + in[1]), r = 0.5 * (in[0] - in[1]);
  const double shear = r * std::sin(2 * theta);
  return {m + r * std::cos(2 * theta), m - r * std::cos(2 * theta), s[zz],
          engineering_shear ? 2 * shear : shear};
}

// In-plane rotation by alpha of a stress (tensor shear) or strain
// (engineering shear) 4-vector, and of a tangent.
Mat4 rotation(double a, bool strain)
{
  // axes rotated by a: Q = [[c, s], [-s, c]], sigma' = Q sigma Q^T.
  // stress:  xx' = c^2 xx + s^2 yy + 2cs xy,  xy' = -cs xx + cs yy + (c^2 - s^2) xy
  // strain:  xx' = c^2 xx + s^2 yy + cs g,    g'  = -2cs xx + 2cs yy + (c^2 - s^2) g
  const double c = std::cos(a), s = std::sin(a);
  const double fs = strain ? 1.0 : 2.0, fg = strain ? 2.0 : 1.0;
  Mat4 Q{};
  Q[0][0] = c * c, Q[0][1] = s * s, Q[0][3] = fs * c * s;
  Q[1][0] = s * s, Q[1][1] = c * c, Q[1][3] = -fs * c * s;
  Q[2][2] = 1;
  Q[3][0] = -fg * c * s, Q[3][1] = fg * c * s, Q[3][3] = c * c - s * s;
  return Q;
}

// --- the return regions, built backwards ----------------------------------------

// Flow vectors in the sorted sextant, written out here (not taken from the
// library): MC potential with psi, cut-off associated.
std::array<Vec3, 6> flows(double psi)
{
  const double q = std::sin(psi);
  return {Vec3{1 + q, 0, -(1 - q)}, Vec3{0, 1 + q, -(1 - q)}, Vec3{1 + q, -(1 - q), 0},
          Vec3{1, 0, 0},           Vec3{0, 1, 0},           Vec3{0, 0, 1}};
}

struct Case
{
  std::string name;
  Region region;
  MohrCoulomb mc;
  Vec3 y;                             // exact returned principal stress
  std::vector<std::pair<int, double>> dl; // plane (enum Plane) -> multiplier (units of kLam)
  bool unique_split = true;           // false at corners with > 3 active planes
  bool mc_active = false, t_active = false;
};

constexpr double kC = 250, kT = 100;
double kLam() { return 300.0 / (2 * kEl.mu()); } // corrections of ~300 Pa

// The cases for friction angle 30 deg and dilatancy psi (t = 100 Pa except for
// the MC apex, which needs t = apex).
std::vector<Case> region_cases(double psi)
{
  const double phi = deg(30), sp = std::sin(phi), cp = std::cos(phi);
  const double kmc = 2 * kC * cp;
  const MohrCoulomb mc{kC, phi, psi, kT};
  const MohrCoulomb mc_apex{kC, phi, psi, std::nullopt};
  const double apex = kC * cp / sp;
  auto s1_on_M = [&](double s3) { return (kmc + s3 * (1 - sp)) / (1 + sp); };
  const double s3_star = (kT * (1 + sp) - kmc) / (1 - sp); // MC meets s1 = t
  const double a = s1_on_M(-1000);
  std::vector<Case> cs = {
      {"mc_plane", Region::mc_plane, mc, {a, -600, -1000}, {{M, 1.0}}, true, true, false},
      {"mc_left_edge", Region::mc_left_edge, mc, {a, a, -1000}, {{M, 1.0}, {M12, 0.6}}, true, true, false},
      {"mc_right_edge", Region::mc_right_edge, mc, {a, -1000, -1000}, {{M, 1.0}, {M23, 0.6}}, true, true, false},
      {"mc_apex", Region::mc_apex, mc_apex, {apex, apex, apex},
       {{M, 0.3}, {M12, 0.1}, {M23, 0.2}, {T1, 0.5}, {T2, 0.4}, {T3, 0.1}}, false, true, true},
      {"tension_plane", Region::tension_plane, mc, {kT, -100, -300}, {{T1, 1.0}}, true, false, true},
      {"tension_edge", Region::tension_edge, mc, {kT, kT, -300}, {{T1, 1.0}, {T2, 0.5}}, true, false, true},
      {"tension_apex", Region::tension_apex, mc, {kT, kT, kT}, {{T1, 1.0}, {T2, 0.6}, {T3, 0.3}}, true, false, true},
      {"mc_tension_edge", Region::mc_tension_edge, mc, {kT, -200, s3_star}, {{M, 1.0}, {T1, 0.7}}, true, true, true},
      {"mc_tension_left_corner", Region::mc_tension_left_corner, mc, {kT, kT, s3_star},
       {{M, 0.5}, {M12, 0.3}, {T1, 0.4}, {T2, 0.2}}, false, true, true},
      {"mc_tension_right_corner", Region::mc_tension_right_corner, mc, {kT, s3_star, s3_star},
       {{M, 0.5}, {M23, 0.3}, {T1, 0.4}}, true, true, true},
  };
  return cs;
}

Vec3 plastic_strain_principal(const Case& c)
{
  const auto b = flows(c.mc.psi);
  Vec3 e{0, 0, 0};
  for (auto [j, l] : c.dl)
    for (int q = 0; q < 3; ++q)
      e[q] += l * kLam() * b[j][q];
  return e;
}

Vec3 trial_principal(const Case& c)
{
  const Vec3 d = D3(kEl, plastic_strain_principal(c));
  return {c.y[0] + d[0], c.y[1] + d[1], c.y[2] + d[2]};
}

double case_scale(const Case& c)
{
  return std::max({std::abs(c.y[0]), std::abs(c.y[2]), c.mc.c});
}

// Gradient of a function of the 4 stress components by central differences
// (the yield function is piecewise linear in principal stresses, so at a
// point inside one plane the difference is exact to round-off).
template <class F>
Vec4 gradient(F f, const Vec4& s, double h)
{
  Vec4 g{};
  for (int j = 0; j < 4; ++j)
  {
    Vec4 sp = s, sm = s;
    sp[j] += h;
    sm[j] -= h;
    g[j] = (f(sp) - f(sm)) / (2 * h);
  }
  return g;
}

// Central-difference tangent of the whole update (trial from strain).
Mat4 fd_tangent(const Vec4& sigma_n, const Vec4& deps, const MohrCoulomb& mc, double rel)
{
  const double h = rel * maxabs4(deps);
  Mat4 T{};
  for (int j = 0; j < 4; ++j)
  {
    Vec4 ep = deps, em = deps;
    ep[j] += h;
    em[j] -= h;
    const Vec4 sp = update(sigma_n, ep, kEl, mc).stress;
    const Vec4 sm = update(sigma_n, em, kEl, mc).stress;
    for (int i = 0; i < 4; ++i)
      T[i][j] = (sp[i] - sm[i]) / (2 * h);
  }
  return T;
}

void expect_tangent_matches_fd(const Vec4& sigma_n, const Vec4& deps, const MohrCoulomb& mc,
                               const std::string& what)
{
  const Result r = update(sigma_n, deps, kEl, mc);
  const Mat4 Tfd = fd_tangent(sigma_n, deps, mc, 1e-7);
  const double scale = maxabs(elastic_matrix(kEl));
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      EXPECT_NEAR(r.tangent[i][j], Tfd[i][j], 1e-6 * scale)
          << what << " entry (" << i << "," << j << ") region " << to_string(r.region);
  // The finite differences must not have crossed into another region.
  for (int j = 0; j < 4; ++j)
    for (double sgn : {-1.0, 1.0})
    {
      Vec4 e = deps;
      e[j] += sgn * 1e-7 * maxabs4(deps);
      EXPECT_EQ(update(sigma_n, e, kEl, mc).region, r.region) << what;
    }
}

const Vec4 kSigmaN{-50, -80, -60, 10}; // some previous stress (elastic)

Vec4 strain_increment_for(const Vec4& trial) // C deps = trial - sigma_n
{
  Vec4 d{};
  for (int i = 0; i < 4; ++i)
    d[i] = trial[i] - kSigmaN[i];
  return compliance(kEl, d);
}

} // namespace

// --- elasticity ------------------------------------------------------------------

// Plane strain: C = E / ((1 + nu)(1 - 2 nu)) [[1-nu, nu, nu, 0], ..., (1-2nu)/2],
// and the oedometric (K0) ratio nu / (1 - nu).
TEST(MohrCoulombElastic, PlaneStrainMatrixAndK0)
{
  const Mat4 C = elastic_matrix(kEl);
  const double E = kEl.E, nu = kEl.nu, f = E / ((1 + nu) * (1 - 2 * nu));
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      EXPECT_NEAR(C[i][j], f * (i == j ? 1 - nu : nu), 1e-9 * f);
  EXPECT_NEAR(C[3][3], f * (1 - 2 * nu) / 2, 1e-9 * f);
  EXPECT_EQ(C[0][3], 0.0);
  const Vec4 s = trial_stress({0, 0, 0, 0}, {0, -1e-4, 0, 0}, kEl);
  EXPECT_NEAR(s[0] / s[1], nu / (1 - nu), 1e-14);
  EXPECT_NEAR(s[2] / s[1], nu / (1 - nu), 1e-14);
}

TEST(MohrCoulombElastic, InsideTheSurfaceNothingChanges)
{
  const MohrCoulomb mc = MohrCoulomb::from_degrees(kC, 30, 30, kT);
  const Mat4 C = elastic_matrix(kEl);
  for (const Vec4& s : {Vec4{-300, -500, -350, 120}, Vec4{0, 0, 0, 0}, Vec4{50, -40, 20, -30},
                        Vec4{-200, -200, -100, 0}})
  {
    const Result r = return_map(s, kEl, mc);
    EXPECT_EQ(r.region, Region::elastic);
    EXPECT_EQ(r.stress, s);
    EXPECT_EQ(r.dlambda, 0.0);
    EXPECT_EQ(r.plastic_strain, (Vec4{0, 0, 0, 0}));
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j)
        EXPECT_NEAR(r.tangent[i][j], C[i][j], 1e-12 * C[0][0]);
    EXPECT_LT(yield_values(s, mc).mohr_coulomb, 0);
  }
}

// Huge cohesion: the plastic model is the elastic one, exactly.
TEST(MohrCoulombElastic, HugeCohesionIsExactlyElastic)
{
  const MohrCoulomb mc = MohrCoulomb::from_degrees(1e30, 30, 0);
  const Mat4 C = elastic_matrix(kEl);
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(-1e-2, 1e-2);
  for (int n = 0; n < 200; ++n)
  {
    const Vec4 deps{u(gen), u(gen), 0, u(gen)};
    const Result r = update(kSigmaN, deps, kEl, mc);
    const Vec4 el = trial_stress(kSigmaN, deps, kEl);
    ASSERT_EQ(r.region, Region::elastic);
    EXPECT_EQ(r.stress, el);
    EXPECT_EQ(r.plastic_strain, (Vec4{0, 0, 0, 0}));
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j)
        EXPECT_NEAR(r.tangent[i][j], C[i][j], 1e-12 * C[0][0]);
  }
}

// --- every return region ------------------------------------------------------------

class Regions : public ::testing::TestWithParam<double> // psi in degrees
{
};

// Each constructed trial lands in its region, on the active planes, with the
// trial's principal axes and ordering, the constructed multipliers and flow.
TEST_P(Regions, ReturnLandsOnTheActiveSurface)
{
  const double psi = deg(GetParam());
  const Mat4 C = elastic_matrix(kEl);
  for (const Case& c : region_cases(psi))
    for (int zz = 0; zz < 3; ++zz)
      for (double theta : {0.0, 0.37, 1.2, -2.0})
      {
        SCOPED_TRACE(c.name + " zz=" + std::to_string(zz) + " theta=" + std::to_string(theta));
        const Vec3 x = trial_principal(c);
        ASSERT_TRUE(x[0] >= x[1] && x[1] >= x[2]);
        const Vec4 trial = embed(x, zz, theta);
        const Result r = return_map(trial, kEl, c.mc);
        const double sc = case_scale(c), tol = 1e-10 * sc;

        EXPECT_EQ(r.region, c.region) << to_string(r.region);
        for (int k = 0; k < 3; ++k)
          EXPECT_NEAR(r.principal[k], c.y[k], tol);
        // Same principal axes (coaxial, rotated back with the trial's
        // eigenvectors) and the same ordering of the three values.
        const Vec4 expect = embed(c.y, zz, theta);
        for (int i = 0; i < 4; ++i)
          EXPECT_NEAR(r.stress[i], expect[i], tol) << "component " << i;

        // On the active surface(s), inside the others.
        const YieldValues f = yield_values(r.stress, c.mc);
        if (c.mc_active)
          EXPECT_NEAR(f.mohr_coulomb, 0, tol);
        else
          EXPECT_LT(f.mohr_coulomb, -1e-3 * sc);
        if (c.t_active)
          EXPECT_NEAR(f.tension, 0, tol);
        else
          EXPECT_LT(f.tension, -1e-3 * sc);

        // Multipliers >= 0; the constructed ones where the split is unique,
        // else the same plastic strain from the reported split.
        const auto b = flows(psi);
        Vec3 ep{0, 0, 0};
        for (int j = 0; j < 6; ++j)
        {
          EXPECT_GE(r.multipliers[j], 0.0);
          for (int q = 0; q < 3; ++q)
            ep[q] += r.multipliers[j] * b[j][q];
        }
        const Vec3 ep_expect = plastic_strain_principal(c);
        if (c.unique_split)
        {
          std::array<double, 6> m{};
          for (auto [j, l] : c.dl)
            m[j] = l * kLam();
          for (int j = 0; j < 6; ++j)
            EXPECT_NEAR(r.multipliers[j], m[j], 1e-9 * kLam()) << "plane " << j;
        }
        for (int q = 0; q < 3; ++q)
          EXPECT_NEAR(ep[q], ep_expect[q], 1e-9 * kLam());

        // The plastic strain is the flow rule, rotated; and the stress
        // correction is C times it.
        const Vec4 dep4 = embed(ep_expect, zz, theta, true);
        for (int i = 0; i < 4; ++i)
          EXPECT_NEAR(r.plastic_strain[i], dep4[i], 1e-9 * kLam());
        const Vec4 corr = matvec(C, r.plastic_strain);
        for (int i = 0; i < 4; ++i)
          EXPECT_NEAR(trial[i] - r.stress[i], corr[i], tol);
      }
}

// On a single plane the return direction is C times the gradient of the
// potential (the yield function itself when psi = phi), the gradient taken
// by finite differences of the yield function of the 4 returned components.
TEST_P(Regions, PlaneReturnFollowsTheFlowDirection)
{
  const double psi = deg(GetParam());
  const Mat4 C = elastic_matrix(kEl);
  for (const Case& c : region_cases(psi))
  {
    if (c.region != Region::mc_plane && c.region != Region::tension_plane)
      continue;
    for (int zz = 0; zz < 3; ++zz)
    {
      SCOPED_TRACE(c.name + " zz=" + std::to_string(zz));
      const Vec4 trial = embed(trial_principal(c), zz, 0.37);
      const Result r = return_map(trial, kEl, c.mc);
      // Potential: MC with phi -> psi (same c), or the cut-off.
      MohrCoulomb pot = c.mc;
      pot.phi = psi;
      pot.tensile_strength = std::nullopt;
      auto g = [&](const Vec4& s)
      {
        return c.region == Region::mc_plane ? yield_values(s, pot).mohr_coulomb
                                            : yield_values(s, c.mc).tension;
      };
      const Vec4 grad = gradient(g, r.stress, 1e-4);
      const Vec4 dir = matvec(C, grad);
      Vec4 corr{};
      for (int i = 0; i < 4; ++i)
        corr[i] = trial[i] - r.stress[i];
      // Collinear with a positive factor, which is the multiplier.
      double num = 0, den = 0;
      for (int i = 0; i < 4; ++i)
        num += corr[i] * dir[i], den += dir[i] * dir[i];
      const double lam = num / den;
      EXPECT_GT(lam, 0);
      EXPECT_NEAR(lam, r.dlambda, 1e-7 * r.dlambda);
      for (int i = 0; i < 4; ++i)
        EXPECT_NEAR(corr[i], lam * dir[i], 1e-7 * maxabs4(corr));
      if (psi == c.mc.phi && c.region == Region::mc_plane)
      {
        // Associated: the gradient of the yield function itself.
        auto f = [&](const Vec4& s) { return yield_values(s, c.mc).mohr_coulomb; };
        const Vec4 gf = gradient(f, r.stress, 1e-4);
        for (int i = 0; i < 4; ++i)
          EXPECT_NEAR(gf[i], grad[i], 1e-7);
      }
    }
  }
}

// The consistent tangent against central differences of the whole update
// (trial from strain), in every region, with in-plane shear (theta != 0) so
// the eigenvector-rotation term is exercised.
TEST_P(Regions, TangentMatchesFiniteDifferences)
{
  const double psi = deg(GetParam());
  for (const Case& c : region_cases(psi))
    for (int zz = 0; zz < 3; ++zz)
      for (double theta : {0.37, 1.9})
      {
        const Vec4 trial = embed(trial_principal(c), zz, theta);
        expect_tangent_matches_fd(kSigmaN, strain_increment_for(trial), c.mc,
                                  c.name + " zz=" + std::to_string(zz) + " theta="
                                      + std::to_string(theta));
      }
}

INSTANTIATE_TEST_SUITE_P(MohrCoulomb, Regions, ::testing::Values(30.0, 0.0, 12.0),
                         [](const auto& p)
                         { return "psi" + std::to_string(static_cast<int>(p.param)); });

// At a corner the principal stresses do not move (dy/dx = 0): when the two
// in-plane values differ, the whole tangent is the rotation (spin) term.
// Without it the tangent would be zero and the finite differences not.
TEST(MohrCoulombTangent, CornerTangentIsPureSpin)
{
  for (const Case& c : region_cases(0.0))
  {
    if (c.region != Region::mc_tension_right_corner)
      continue;
    // zz = s2 (= s3*): the in-plane pair is (t, s3*), distinct.
    const Vec4 trial = embed(trial_principal(c), 1, 0.37);
    const Vec4 deps = strain_increment_for(trial);
    const Result r = update(kSigmaN, deps, kEl, c.mc);
    ASSERT_EQ(r.region, Region::mc_tension_right_corner);
    EXPECT_GT(maxabs(r.tangent), 1e-2 * maxabs(elastic_matrix(kEl)));
    // Only the in-plane shear direction moves: rows and columns of zz are 0.
    for (int i = 0; i < 4; ++i)
    {
      EXPECT_NEAR(r.tangent[2][i], 0, 1e-9 * kEl.E);
      EXPECT_NEAR(r.tangent[i][2], 0, 1e-9 * kEl.E);
    }
    expect_tangent_matches_fd(kSigmaN, deps, c.mc, "right corner, zz = s2");
  }
}

// Equal in-plane eigenvalues (trial with sigma_xx = sigma_yy, sigma_xy = 0):
// the rotation term takes its limit. Checked in regions that keep the tie
// (elastic, edges) and one that keeps it without pinning it (cut-off plane
// with zz = s1).
TEST(MohrCoulombTangent, EqualInPlaneEigenvalues)
{
  const double phi = deg(30);
  for (double psi : {phi, 0.0})
  {
    const MohrCoulomb mc{kC, phi, psi, kT};
    const auto b = flows(psi);
    const double sp = std::sin(phi), kmc = 2 * kC * std::cos(phi);
    const double a = (kmc - 1000 * (1 - sp)) / (1 + sp);
    struct Tie
    {
      const char* name;
      Region region;
      Vec3 y;
      std::vector<std::pair<int, double>> dl;
      int zz;
    };
    const std::vector<Tie> ties = {
        {"elastic", Region::elastic, {-200, -200, -400}, {}, 2},
        {"left edge, tie in-plane", Region::mc_left_edge, {a, a, -1000}, {{M, 0.8}, {M12, 0.8}}, 2},
        {"right edge, tie in-plane", Region::mc_right_edge, {a, -1000, -1000}, {{M, 0.8}, {M23, 0.8}}, 0},
        {"tension edge, tie in-plane", Region::tension_edge, {kT, kT, -300}, {{T1, 0.7}, {T2, 0.7}}, 2},
        {"tension plane, zz = s1", Region::tension_plane, {kT, -200, -200}, {{T1, 1.0}}, 0},
        // Nearly equal in-plane trial values (x_a - x_b ~ 1e-12 relative), the
        // result tied: the spin factor (y_a - y_b)/(x_a - x_b) must be 0, not
        // round-off divided by round-off.
        {"left edge, near tie", Region::mc_left_edge, {a, a, -1000}, {{M, 0.8}, {M12, 0.8 * (1 - 1e-12)}}, 2},
        {"tension edge, near tie", Region::tension_edge, {kT, kT, -300}, {{T1, 0.7}, {T2, 0.7 * (1 - 1e-12)}}, 2},
        // ... and not tied: the factor is 1 (the cut-off plane does not move
        // the in-plane pair apart), to be computed from the plastic strain,
        // not as a difference of two stresses of size 200 Pa.
        {"tension plane, near tie", Region::tension_plane, {kT, -200, -200 - 4e-10}, {{T1, 1.0}}, 0},
    };
    for (const Tie& t : ties)
    {
      Vec3 ep{0, 0, 0};
      for (auto [j, l] : t.dl)
        for (int q = 0; q < 3; ++q)
          ep[q] += l * kLam() * b[j][q];
      const Vec3 d = D3(kEl, ep);
      const Vec3 x{t.y[0] + d[0], t.y[1] + d[1], t.y[2] + d[2]};
      const bool near = std::string(t.name).find("near") != std::string::npos;
      const Vec4 trial = embed(x, t.zz, near ? 0.37 : 0.0);
      if (!near)
      {
        ASSERT_EQ(trial[0], trial[1]) << t.name; // exactly equal in-plane values
        ASSERT_EQ(trial[3], 0.0);
      }
      const Vec4 deps = strain_increment_for(trial);
      const Result r = update(kSigmaN, deps, kEl, mc);
      EXPECT_EQ(r.region, t.region) << t.name;
      for (double v : r.tangent[0])
        EXPECT_TRUE(std::isfinite(v));
      expect_tangent_matches_fd(kSigmaN, deps, mc, t.name);
    }
  }
}

// --- invariance -------------------------------------------------------------------

// Rotating the in-plane axes of the input rotates the output: stress and
// plastic strain rotate, the tangent transforms as Q_s T Q_e^-1, the region
// and the multipliers stay.
TEST(MohrCoulombInvariance, InPlaneRotation)
{
  std::vector<std::pair<Vec4, MohrCoulomb>> inputs;
  for (double psi : {deg(30), 0.0})
    for (const Case& c : region_cases(psi))
      for (int zz = 0; zz < 3; ++zz)
        inputs.push_back({embed(trial_principal(c), zz, 0.2 + zz), c.mc});
  for (const auto& [trial, mc] : inputs)
    for (double alpha : {0.3, 1.0, -2.5})
    {
      const Mat4 Qs = rotation(alpha, false), Qe = rotation(alpha, true);
      const Mat4 Qe_inv = rotation(-alpha, true);
      const Result r0 = return_map(trial, kEl, mc);
      const Result r1 = return_map(matvec(Qs, trial), kEl, mc);
      ASSERT_EQ(r0.region, r1.region);
      const Vec4 s_rot = matvec(Qs, r0.stress), e_rot = matvec(Qe, r0.plastic_strain);
      const double sc = maxabs4(trial);
      for (int i = 0; i < 4; ++i)
      {
        EXPECT_NEAR(r1.stress[i], s_rot[i], 1e-10 * sc);
        EXPECT_NEAR(r1.plastic_strain[i], e_rot[i], 1e-10 * sc / kEl.mu());
      }
      const Mat4 T_rot = matmul(matmul(Qs, r0.tangent), Qe_inv);
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
          EXPECT_NEAR(r1.tangent[i][j], T_rot[i][j], 1e-9 * kEl.E);
      EXPECT_NEAR(r1.dlambda, r0.dlambda, 1e-10 * r0.dlambda + 1e-300);
    }
}

// --- the regions partition principal stress space ------------------------------------

// For random trials, exactly one answer: every candidate region that passes
// the consistency checks gives the same stress (several only on region
// boundaries), and at least one passes. For psi < phi this is the property the
// return algorithm relies on ([CDA] 2007); for psi = phi it is the uniqueness
// of the projection. The returned stress is admissible to round-off.
TEST(MohrCoulombRegions, PartitionPrincipalSpace)
{
  struct Cfg
  {
    double phi, psi;
    std::optional<double> t;
    double c = kC;
  };
  const std::vector<Cfg> cfgs = {
      {30, 30, kT}, {30, 0, kT}, {30, 15, kT}, {30, 30, std::nullopt}, {30, 0, std::nullopt},
      {30, 0, 0.0}, {10, 0, 50.0}, {45, 5, std::nullopt}, {0, 0, std::nullopt}, {0, 0, 200.0},
      {31, 0, std::nullopt, 0.0}, // cohesionless: apex and cut-off at the origin
  };
  std::mt19937 gen(12345);
  for (const Cfg& cfg : cfgs)
  {
    const MohrCoulomb mc = MohrCoulomb::from_degrees(cfg.c, cfg.phi, cfg.psi, cfg.t);
    const double ap = std::isfinite(mc.apex()) ? mc.apex() : 500.0;
    std::uniform_real_distribution<double> wide(-4000, 2 * ap + 200);
    std::normal_distribution<double> near(0, 30);
    int by_region[11] = {};
    for (int n = 0; n < 20000; ++n)
    {
      Vec3 x;
      if (n % 3 == 0) // concentrated around the apex / cut-off corners
        x = {ap + near(gen) * 5, ap + near(gen) * 5, ap + near(gen) * 5};
      else
        x = {wide(gen), wide(gen), wide(gen)};
      std::sort(x.begin(), x.end(), std::greater<>());
      const auto all = detail::consistent_returns(x, kEl, mc);
      ASSERT_GE(all.size(), 1u) << "gap at (" << x[0] << ", " << x[1] << ", " << x[2]
                                << ") phi " << cfg.phi << " psi " << cfg.psi;
      const double sc = std::max({std::abs(x[0]), std::abs(x[2]), kC});
      for (const auto& r : all)
        for (int k = 0; k < 3; ++k)
          ASSERT_NEAR(r.y[k], all[0].y[k], 1e-9 * sc)
              << "overlap " << to_string(all[0].region) << " / " << to_string(r.region)
              << " at (" << x[0] << ", " << x[1] << ", " << x[2] << ") phi " << cfg.phi
              << " psi " << cfg.psi;
      const auto pr = detail::return_principal(x, kEl, mc);
      ++by_region[static_cast<int>(pr.region)];
      const YieldValues f = yield_values({pr.y[0], pr.y[2], pr.y[1], 0}, mc);
      EXPECT_LE(f.mohr_coulomb, 1e-12 * sc);
      EXPECT_LE(f.tension, 1e-12 * sc);
      EXPECT_TRUE(pr.y[0] >= pr.y[1] && pr.y[1] >= pr.y[2]);
    }
    // The sampling reached the plastic regions (not a vacuous pass).
    EXPECT_GT(by_region[static_cast<int>(Region::mc_plane)], 100);
    if (cfg.t || cfg.c == 0)
    {
      EXPECT_GT(by_region[static_cast<int>(Region::tension_plane)]
                    + by_region[static_cast<int>(Region::tension_apex)]
                    + by_region[static_cast<int>(Region::mc_apex)],
                10);
    }
  }
}

// Associated flow: the return is the closest admissible point in the
// complementary-energy norm |x - y|_{D^-1}. Compared with random admissible
// principal stresses (any ordering) and with small admissible perturbations
// of the answer.
namespace
{
/// The complementary energy norm (squared) of a principal stress difference.
double energy(const Vec3& d)
{
  const double tr = d[0] + d[1] + d[2];
  double s = 0;
  for (int i = 0; i < 3; ++i)
    s += d[i] * ((1 + kEl.nu) * d[i] - kEl.nu * tr) / kEl.E;
  return s;
}
} // namespace

TEST(MohrCoulombRegions, AssociatedReturnIsTheClosestPoint)
{
  for (std::optional<double> t : {std::optional<double>(kT), std::optional<double>()})
  {
    const MohrCoulomb mc = MohrCoulomb::from_degrees(kC, 30, 30, t);
    std::mt19937 gen(99);
    std::uniform_real_distribution<double> wide(-3000, 1200);
    std::normal_distribution<double> small(0, 20);
    for (int n = 0; n < 2000; ++n)
    {
      Vec3 x{wide(gen), wide(gen), wide(gen)};
      std::sort(x.begin(), x.end(), std::greater<>());
      const auto pr = detail::return_principal(x, kEl, mc);
      const double d0 = energy({x[0] - pr.y[0], x[1] - pr.y[1], x[2] - pr.y[2]});
      const double tol = 1e-9 * (d0 + 1e-12);
      for (int m = 0; m < 100; ++m)
      {
        Vec3 z = m % 2 ? Vec3{wide(gen), wide(gen), wide(gen)}
                       : Vec3{pr.y[0] + small(gen), pr.y[1] + small(gen), pr.y[2] + small(gen)};
        const YieldValues f = yield_values({z[0], z[1], z[2], 0}, mc); // sorts internally
        if (f.mohr_coulomb > 0 || f.tension > 0)
          continue;
        const double dz = energy({x[0] - z[0], x[1] - z[1], x[2] - z[2]});
        EXPECT_GE(dz, d0 - tol) << to_string(pr.region);
      }
    }
  }
}

// --- closed forms on strain paths ----------------------------------------------------

// Pure in-plane shear, plane strain: eps_xx = eps_yy = eps_zz = 0, gamma_xy
// growing from a stress-free state. By symmetry sigma_xx = sigma_yy = p and the
// principal axes stay at 45 deg: s1 = p + tau, s3 = p - tau, and sigma_zz (0
// before yield) is the intermediate value. Yield: f = 2 tau + 2 p sin(phi)
// - 2 c cos(phi) = 0, first at p = 0: tau_y = c cos(phi), gamma_y = tau_y / mu.
// On the main plane (dl per unit strain, L = lambda, G = mu, a = gradient of f,
// b = that of g, all in principal axes (s1, zz, s3)):
//   strain rate (dg/2, 0, -dg/2), D of it (G dg, 0, -G dg);
//   consistency a . (D e - dl D b) = 0  =>  dl = 2 G dg / (a . D b),
//   a . D b = 4 L sin(phi) sin(psi) + 4 G (1 + sin(phi) sin(psi));
//   d tau = G dg - 2 G dl,  d p = -2 sin(psi)(L + G) dl; hence
//   d tau / d gamma = G k (L + G) / (G + k (L + G)),   k = sin(phi) sin(psi).
// So with psi = 0 the shear stress stops at tau = c cos(phi) (for phi = 0,
// Tresca, at tau = c): a true limit, p stays 0. With psi > 0 (e.g. associated)
// there is NO limit on this path: the constrained dilatancy builds up
// compression (p < 0) and tau keeps rising along the yield line
// tau = c cos(phi) - p sin(phi), at the slope above. The step size does not
// matter: the flow direction is constant, so backward Euler is exact.
TEST(MohrCoulombPaths, PlaneStrainPureShear)
{
  const double G = kEl.mu(), L = kEl.lambda();
  for (auto [phi_d, psi_d] : {std::pair{30.0, 0.0}, {0.0, 0.0}, {30.0, 30.0}, {30.0, 15.0}, {20.0, 20.0}})
  {
    const MohrCoulomb mc = MohrCoulomb::from_degrees(kC, phi_d, psi_d);
    const double sp = std::sin(mc.phi), k = sp * std::sin(mc.psi);
    const double tau_y = kC * std::cos(mc.phi), gamma_y = tau_y / G;
    const double slope = G * k * (L + G) / (G + k * (L + G));
    Vec4 sigma{0, 0, 0, 0};
    double gamma = 0;
    const int steps = 40;
    const double dg = 4.0 * gamma_y / steps * 1.0137; // not a divisor of gamma_y
    for (int n = 0; n < steps; ++n)
    {
      const Result r = update(sigma, {0, 0, 0, dg}, kEl, mc);
      sigma = r.stress;
      gamma += dg;
      const double tau = sigma[3];
      SCOPED_TRACE("phi " + std::to_string(phi_d) + " psi " + std::to_string(psi_d));
      EXPECT_NEAR(sigma[0], sigma[1], 1e-12 * tau_y);
      if (gamma <= gamma_y)
      {
        EXPECT_EQ(r.region, Region::elastic);
        EXPECT_NEAR(tau, G * gamma, 1e-10 * tau_y);
      }
      else
      {
        ASSERT_EQ(r.region, Region::mc_plane);
        EXPECT_NEAR(tau, tau_y + slope * (gamma - gamma_y), 1e-10 * tau_y);
        EXPECT_NEAR(yield_values(sigma, mc).mohr_coulomb, 0, 1e-10 * tau_y);
        if (psi_d == 0)
        {
          EXPECT_NEAR(tau, tau_y, 1e-10 * tau_y); // the limit
          EXPECT_NEAR(sigma[0], 0, 1e-10 * tau_y);
        }
        else
          EXPECT_LT(sigma[0], 0); // dilatancy against the constraint
        // The tangent predicts the slope: d sigma_xy / d gamma.
        EXPECT_NEAR(r.tangent[3][3], slope, 1e-9 * G);
      }
      // sigma_zz intermediate (the plane-strain assumption of the closed form).
      EXPECT_LE(sigma[2], sigma[0] + std::abs(tau) + 1e-9 * tau_y);
      EXPECT_GE(sigma[2], sigma[0] - std::abs(tau) - 1e-9 * tau_y);
    }
  }
}

// Oedometric compression (eps_xx = eps_zz = 0, eps_yy decreasing), nu = 0.2:
// K0 = nu/(1 - nu) = 0.25 is below the active ratio Ka = (1 - sin phi)/(1 +
// sin phi) = 1/3, so the path yields, and since sigma_xx = sigma_zz = s1 = s2
// it yields on the left edge. There f = 0 gives the horizontal stress
//   sigma_h = Ka sigma_v + 2 c cos(phi) / (1 + sin(phi)),
// and the path stays on that line; the tangent's d sigma_yy / d eps_yy
// is the slope of the computed path.
TEST(MohrCoulombPaths, OedometerYieldsOnTheLeftEdgeAndStaysThere)
{
  const Elastic el{1e7, 0.2};
  for (double psi_d : {30.0, 0.0})
  {
    const MohrCoulomb mc = MohrCoulomb::from_degrees(kC, 30, psi_d);
    const double sp = 0.5, Ka = (1 - sp) / (1 + sp), q = 2 * kC * std::cos(mc.phi) / (1 + sp);
    Vec4 sigma{0, 0, 0, 0};
    const double de = -2e-5;
    int plastic = 0;
    double prev_syy = 0, prev_slope = 0;
    for (int n = 0; n < 60; ++n)
    {
      const Result r = update(sigma, {0, de, 0, 0}, el, mc);
      const double dsyy = r.stress[1] - sigma[1];
      sigma = r.stress;
      EXPECT_EQ(sigma[0], sigma[2]); // xx and zz tied, exactly
      if (r.region == Region::elastic)
      {
        EXPECT_EQ(plastic, 0) << "elastic after yield at step " << n;
        EXPECT_NEAR(sigma[0] / sigma[1], el.nu / (1 - el.nu), 1e-12);
        continue;
      }
      ASSERT_EQ(r.region, Region::mc_left_edge) << "step " << n;
      EXPECT_NEAR(sigma[0], Ka * sigma[1] + q, 1e-10 * std::abs(sigma[1]));
      EXPECT_NEAR(yield_values(sigma, mc).mohr_coulomb, 0, 1e-10 * std::abs(sigma[1]));
      if (plastic > 0) // a full plastic step: its slope is the tangent's
      {
        EXPECT_NEAR(dsyy / de, r.tangent[1][1], 1e-6 * el.E);
        EXPECT_NEAR(r.tangent[1][1], prev_slope, 1e-9 * el.E);
      }
      prev_slope = r.tangent[1][1];
      prev_syy = sigma[1];
      ++plastic;
    }
    EXPECT_GT(plastic, 20);
    EXPECT_LT(prev_syy, 0);
  }
}

// Plane-strain biaxial test under mixed control, solved by Newton with the
// consistent tangent: sigma_xx = -p0 held (eps_xx the unknown), eps_yy
// decreasing, eps_zz = 0. With s1 = sigma_xx, s3 = sigma_yy on the main plane
// (sigma_zz intermediate), f = 0 gives the limit
//   sigma_yy = -(p0 Kp + sigma_c),  Kp = (1 + sin phi)/(1 - sin phi),
//   sigma_c = 2 c cos(phi) / (1 - sin phi),
// for either psi, and the stress then stays there (perfect plasticity: with
// sigma_xx and sigma_yy fixed and no plastic eps_zz on the main plane, sigma_zz
// is fixed too). The response is piecewise linear, so Newton with the exact
// tangent converges in one iteration per region (two at the yield step).
TEST(MohrCoulombPaths, BiaxialNewtonReachesTheLimitAndStays)
{
  const double p0 = 200;
  for (double psi_d : {30.0, 0.0})
  {
    const MohrCoulomb mc = MohrCoulomb::from_degrees(kC, 30, psi_d);
    const double sp = 0.5, Kp = (1 + sp) / (1 - sp), sc = 2 * kC * std::cos(mc.phi) / (1 - sp);
    const double limit = -(p0 * Kp + sc);
    Vec4 sigma{-p0, -p0, -p0, 0};
    int at_limit = 0;
    for (int n = 0; n < 40; ++n)
    {
      Vec4 deps{0, -1e-5, 0, 0};
      Result r;
      int it = 0;
      for (; it < 10; ++it)
      {
        r = update(sigma, deps, kEl, mc);
        const double res = r.stress[0] + p0;
        if (std::abs(res) <= 1e-10 * p0)
          break;
        deps[0] -= res / r.tangent[0][0];
      }
      EXPECT_LE(it, 2) << "Newton iterations at step " << n;
      sigma = r.stress;
      EXPECT_NEAR(sigma[0], -p0, 1e-10 * p0);
      EXPECT_GE(sigma[1], limit - 1e-10 * std::abs(limit));
      if (r.region != Region::elastic)
      {
        ASSERT_EQ(r.region, Region::mc_plane);
        EXPECT_NEAR(sigma[1], limit, 1e-10 * std::abs(limit));
        ++at_limit;
      }
    }
    EXPECT_GT(at_limit, 10);
  }
}

// Uniaxial extension (eps_xx growing, the others 0) with a cut-off t below the
// MC tensile strength: s1 = sigma_xx reaches t (sigma_yy = sigma_zz =
// lambda/(lambda + 2 mu) t at that moment, inside the MC cone), then the
// cut-off flows along e_x only and the stress stays at (t, nu' t, nu' t).
TEST(MohrCoulombPaths, UniaxialExtensionStopsAtTheCutOff)
{
  const double t = 50;
  const MohrCoulomb mc = MohrCoulomb::from_degrees(kC, 30, 0, t);
  const double L = kEl.lambda(), G = kEl.mu(), lat = L / (L + 2 * G) * t;
  Vec4 sigma{0, 0, 0, 0};
  int plastic = 0;
  for (int n = 0; n < 30; ++n)
  {
    const Result r = update(sigma, {1e-6, 0, 0, 0}, kEl, mc);
    sigma = r.stress;
    if (r.region == Region::elastic)
      continue;
    ASSERT_EQ(r.region, Region::tension_plane);
    EXPECT_NEAR(sigma[0], t, 1e-12 * t);
    EXPECT_NEAR(sigma[1], lat, 1e-10 * t);
    EXPECT_NEAR(sigma[2], lat, 1e-10 * t);
    EXPECT_LT(yield_values(sigma, mc).mohr_coulomb, 0);
    // After yield nothing but the cut-off's own flow: d sigma / d eps_xx = 0.
    for (int i = 0; i < 4; ++i)
      EXPECT_NEAR(r.tangent[i][0], 0, 1e-9 * kEl.E);
    ++plastic;
  }
  EXPECT_GT(plastic, 10);
}

// --- parameters ---------------------------------------------------------------------

TEST(MohrCoulombParameters, DefaultCutOffIsTheApex)
{
  const MohrCoulomb mc = MohrCoulomb::from_degrees(kC, 30, 10);
  EXPECT_NEAR(mc.apex(), kC / std::tan(deg(30)), 1e-12 * kC);
  EXPECT_EQ(mc.tension(), mc.apex());
  EXPECT_TRUE(std::isinf(MohrCoulomb::from_degrees(kC, 0, 0).tension()));
  EXPECT_TRUE(std::isinf(yield_values({0, 0, 0, 0}, MohrCoulomb::from_degrees(kC, 0, 0)).tension));
}

TEST(MohrCoulombParameters, InvalidInputThrows)
{
  const Vec4 s{-1, -2, -1, 0};
  EXPECT_THROW(return_map(s, kEl, MohrCoulomb::from_degrees(kC, 20, 25)), std::invalid_argument);
  EXPECT_THROW(return_map(s, kEl, MohrCoulomb::from_degrees(kC, 30, 0, 1000.0)), std::invalid_argument);
  EXPECT_THROW(return_map(s, kEl, MohrCoulomb::from_degrees(kC, 30, 0, -1.0)), std::invalid_argument);
  EXPECT_THROW(return_map(s, kEl, MohrCoulomb::from_degrees(-1, 30, 0)), std::invalid_argument);
  EXPECT_THROW(return_map(s, kEl, MohrCoulomb::from_degrees(kC, 90, 0)), std::invalid_argument);
  EXPECT_THROW(return_map(s, Elastic{1e7, 0.5}, MohrCoulomb::from_degrees(kC, 30, 0)),
               std::invalid_argument);
  EXPECT_THROW(return_map(s, Elastic{0, 0.3}, MohrCoulomb::from_degrees(kC, 30, 0)),
               std::invalid_argument);
  EXPECT_THROW(return_map({std::nan(""), 0, 0, 0}, kEl, MohrCoulomb::from_degrees(kC, 30, 0)),
               std::invalid_argument);
  EXPECT_NO_THROW(return_map(s, kEl, MohrCoulomb::from_degrees(kC, 30, 30, 0.0)));
}

// --- the rounded apex (MohrCoulomb::apex_rounding) ------------------------------

namespace
{
/// The rounded surface from its definition, for sorted s1 >= s2 >= s3:
/// sin(phi) s_m + sqrt(R^2 + (eps c cos phi)^2) - c cos(phi).
double rounded_f(const Vec3& s, const MohrCoulomb& mc)
{
  const double sp = std::sin(mc.phi), cc = mc.c * std::cos(mc.phi);
  const double R = 0.5 * (s[0] - s[2]) + (s[0] + s[2] - 2 * s[1]) * sp / 6;
  return sp * (s[0] + s[1] + s[2]) / 3 + std::hypot(R, mc.apex_rounding * cc) - cc;
}
MohrCoulomb rounded_mc(double eps)
{
  MohrCoulomb mc = MohrCoulomb::from_degrees(200, 31, 31);
  mc.apex_rounding = eps;
  return mc;
}
} // namespace

// Associated flow on the rounded surface: the return lands on it, keeps the
// ordering, and is the closest admissible point in the complementary-energy
// norm (random trials over all regions, tension beyond the apex included).
TEST(MohrCoulombRounded, ReturnIsTheClosestPointOnTheSurface)
{
  const MohrCoulomb mc = rounded_mc(0.05);
  ASSERT_TRUE(mc.rounded());
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> wide(-3000, 1500);
  std::normal_distribution<double> small(0, 20);
  int plastic = 0;
  for (int n = 0; n < 2000; ++n)
  {
    Vec3 x{wide(gen), wide(gen), wide(gen)};
    if (n % 10 == 0) // near the hydrostatic axis, beyond the tip
      x = Vec3{400 + small(gen), 400 + small(gen), 400 + small(gen)};
    std::sort(x.begin(), x.end(), std::greater<>());
    const auto pr = detail::return_principal(x, kEl, mc);
    if (pr.region == Region::elastic)
    {
      EXPECT_LE(rounded_f(x, mc), 0);
      continue;
    }
    ++plastic;
    EXPECT_NEAR(rounded_f(pr.y, mc), 0, 1e-9 * mc.c);
    EXPECT_GE(pr.y[0], pr.y[1] - 1e-9 * mc.c);
    EXPECT_GE(pr.y[1], pr.y[2] - 1e-9 * mc.c);
    const double d0 = energy({x[0] - pr.y[0], x[1] - pr.y[1], x[2] - pr.y[2]});
    for (int m = 0; m < 100; ++m)
    {
      Vec3 z = m % 2 ? Vec3{wide(gen), wide(gen), wide(gen)}
                     : Vec3{pr.y[0] + small(gen), pr.y[1] + small(gen), pr.y[2] + small(gen)};
      std::sort(z.begin(), z.end(), std::greater<>());
      if (rounded_f(z, mc) > 0)
        continue;
      EXPECT_GE(energy({x[0] - z[0], x[1] - z[1], x[2] - z[2]}), d0 * (1 - 1e-9))
          << to_string(pr.region);
    }
  }
  EXPECT_GT(plastic, 1000);
}

// The consistent tangent of the rounded return against central differences
// of the whole update, on the surface, its two edges and near the tip.
TEST(MohrCoulombRounded, TangentMatchesFiniteDifferences)
{
  const MohrCoulomb mc = rounded_mc(0.05);
  const double apex = mc.apex();
  const std::vector<std::pair<std::string, Vec3>> trials{
      {"plane", {100, -300, -900}},
      {"left edge", {200, 150, -900}},
      {"right edge", {100, -700, -720}},
      {"near the tip", {1.4 * apex, 1.3 * apex, 1.2 * apex}}};
  // (Not exactly on the hydrostatic axis: R is the hexagon's radius, whose
  // square has no second derivative there, so neither has the return.)
  std::vector<Region> seen;
  for (const auto& [name, x] : trials)
    for (int zz = 0; zz < 3; ++zz)
      for (double theta : {0.37, 1.9})
      {
        const Vec4 trial = embed(x, zz, theta);
        seen.push_back(update(kSigmaN, strain_increment_for(trial), kEl, mc).region);
        expect_tangent_matches_fd(kSigmaN, strain_increment_for(trial), mc,
                                  name + " zz=" + std::to_string(zz));
      }
  for (Region g : {Region::mc_plane, Region::mc_left_edge, Region::mc_right_edge})
    EXPECT_NE(std::find(seen.begin(), seen.end(), g), seen.end()) << to_string(g);
}

// What the rounding is for: beyond the apex the sharp return goes to the
// apex vertex, where the tangent is zero; the rounded one goes to the smooth
// tip, (1 - eps) c cot(phi), with stiffness left. Far from the apex the two
// surfaces agree to eps^2 / 2 of the shear strength.
TEST(MohrCoulombRounded, TheTipIsSmoothAndFarFromItTheSurfaceIsMohrCoulomb)
{
  const double eps = 0.05;
  const MohrCoulomb mc = rounded_mc(eps), sharp = MohrCoulomb::from_degrees(200, 31, 31);
  const double a = sharp.apex();
  const Vec4 trial = embed({1.5 * a, 1.5 * a, 1.5 * a}, 2, 0.0);
  const Result rs = return_map(trial, kEl, sharp), rr = return_map(trial, kEl, mc);
  EXPECT_EQ(rs.region, Region::mc_apex);
  EXPECT_NEAR(maxabs(rs.tangent), 0, 1e-9 * maxabs(elastic_matrix(kEl)));
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(rr.principal[i], (1 - eps) * a, 1e-9 * a);
  // Shear stiffness at the tip: the surface is curved there, not a vertex.
  EXPECT_GT(rr.tangent[3][3], 1e-3 * elastic_matrix(kEl)[3][3]);
  // Uniaxial compression strength: 2 c cos(phi) / (1 - sin(phi)) for MC.
  const double sp = std::sin(mc.phi), sc = 2 * mc.c * std::cos(mc.phi) / (1 - sp);
  // On the meridian (0, 0, -q): f = -q s/3 + sqrt(R^2 + A^2) - c cos(phi),
  // R = q/2 - q s/6; solved by bisection for the rounded one.
  double lo = 0, hi = 2 * sc;
  for (int k = 0; k < 200; ++k)
  {
    const double q = 0.5 * (lo + hi);
    (rounded_f({0, 0, -q}, mc) > 0 ? hi : lo) = q;
  }
  EXPECT_LT(lo, sc);
  EXPECT_NEAR(lo / sc, 1.0, 0.5 * eps * eps);
  // eps -> 0 is the sharp surface.
  const MohrCoulomb tiny = rounded_mc(1e-9);
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> wide(-3000, 200);
  for (int n = 0; n < 200; ++n)
  {
    Vec3 x{wide(gen), wide(gen), wide(gen)};
    std::sort(x.begin(), x.end(), std::greater<>());
    const auto p0 = detail::return_principal(x, kEl, sharp);
    const auto p1 = detail::return_principal(x, kEl, tiny);
    for (int i = 0; i < 3; ++i)
      EXPECT_NEAR(p1.y[i], p0.y[i], 1e-6 * mc.c) << to_string(p0.region);
  }
}
