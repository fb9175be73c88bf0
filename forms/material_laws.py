# The powder's laws as cell expressions (DG0, evaluated at the midpoint):
# what the driver evaluates after each equilibrium solve to update density
# and moduli, the stress history and the cohesion (docs/model.md sections
# 3-5).
#
# Inputs: the DG0 stress tensor of the last solve (stress_cell), the history
# s1_hist; law coefficients as constants (from the material file).
#
# Declared for FFCx:
#   rho_new           bulk density from the mean stress s = (s_h + s_v)/2
#   Ex_new, Ey_new    moduli: isotropic closure E(rho(s)) in both (closure_kind
#                     0); the published stress-induced orthotropic closure
#                     Ex = E(rho(s_h)), Ey = E(rho(s_v)), with Ey/Ex clamped to
#                     [1/max_anisotropy, max_anisotropy] (1; positive
#                     definiteness needs nu^2 Ey/Ex < 1); or the stress-ratio
#                     closure (2): sqrt(Ex Ey) = E(rho(s)), the modulus of the
#                     cell's density, and ln(Ey/Ex) = ln R tanh(p ln(s_v/s_h)
#                     / ln R), R = max_anisotropy, p = d ln E / d ln s of the
#                     laws: the published anisotropy (s_v/s_h)^p where it is
#                     moderate, saturated smoothly at R. The floors act on
#                     the scale only, so no direction feeds on itself
#                     (docs/orthotropic_closure.md: well posed where the
#                     published closure is not)
#   clamped           1 where the anisotropy clamp acted (closure 1)
#   s1_hist_new       running maximum of the major principal compressive stress
#   cohesion          c = c0 + c1 s1_hist
#   cohesion_now      c = c0 + c1 max(s1_hist, s1 of stress_cell): the
#                     strength of a cell while it consolidates (the
#                     elastoplastic filling's fixed point)
#   K_ratio           s_h / s_v (lateral pressure ratio), 0 where s_v <= 0

from ufl import (And, Coefficient, Constant, FiniteElement, TensorElement,
                 conditional, exp, gt, ln, lt, Or, max_value, sqrt, tanh, triangle)
import powder_mechanics as pm

cell = triangle
DG0 = FiniteElement("Discontinuous Lagrange", cell, 0)
stress_cell = Coefficient(TensorElement("Discontinuous Lagrange", cell, 0))
s1_hist = Coefficient(DG0)

rho_a = Constant(cell)
rho_b = Constant(cell)
rho0 = Constant(cell)
s_min = Constant(cell)
E_a = Constant(cell)
E_b = Constant(cell)
E0 = Constant(cell)
c0 = Constant(cell)
c1 = Constant(cell)
closure_kind = Constant(cell)     # 0: isotropic, 1: stress-induced (published), 2: stress ratio
max_anisotropy = Constant(cell)   # bound on Ey/Ex and Ex/Ey


def rho_of(s):
    return pm.density_law(s, rho_a, rho_b, rho0, s_min)


def E_of(s):
    return pm.modulus_law(rho_of(s), E_a, E_b, E0)


s_h, s_v, tau = pm.compressive_components(stress_cell)
s_mean = pm.mean_stress(stress_cell)

rho_new = rho_of(s_mean)

# Orthotropic closure, clamped about the geometric mean of the two moduli.
Ex_o, Ey_o = E_of(s_h), E_of(s_v)
ratio = Ey_o / Ex_o
too_stiff_y = gt(ratio, max_anisotropy)
too_stiff_x = lt(ratio, 1 / max_anisotropy)
geometric_mean = sqrt(Ex_o * Ey_o)
Ex_clamped = conditional(too_stiff_y, geometric_mean / sqrt(max_anisotropy),
                         conditional(too_stiff_x, geometric_mean * sqrt(max_anisotropy), Ex_o))
Ey_clamped = conditional(too_stiff_y, geometric_mean * sqrt(max_anisotropy),
                         conditional(too_stiff_x, geometric_mean / sqrt(max_anisotropy), Ey_o))
E_iso = E_of(s_mean)

# Stress-ratio closure: the anisotropy t = ln(Ey/Ex) is a bounded, monotone
# function of ln(s_v/s_h) with slope at most p < 1 (a unique state in every
# cell at fixed strain); a direction in tension saturates it.
p_laws = E_b * rho_a
ln_bound = ln(max_anisotropy)
both_compressed = And(gt(s_h, 0), gt(s_v, 0))
ln_ratio = ln(max_value(s_v, 1e-300) / max_value(s_h, 1e-300))
t_ratio = conditional(both_compressed, ln_bound * tanh(p_laws * ln_ratio / ln_bound),
                      conditional(gt(s_v, 0), ln_bound, conditional(gt(s_h, 0), -ln_bound, 0)))
Ex_ratio = E_iso * exp(-t_ratio / 2)
Ey_ratio = E_iso * exp(t_ratio / 2)

published = And(gt(closure_kind, 0.5), lt(closure_kind, 1.5))
ratio_closure = gt(closure_kind, 1.5)
Ex_new = conditional(published, Ex_clamped, conditional(ratio_closure, Ex_ratio, E_iso))
Ey_new = conditional(published, Ey_clamped, conditional(ratio_closure, Ey_ratio, E_iso))
clamped = conditional(published, conditional(Or(too_stiff_x, too_stiff_y), 1, 0), 0)

s1_hist_new = max_value(s1_hist, pm.major_principal_stress(stress_cell))
cohesion = pm.cohesion_law(s1_hist, c0, c1)
cohesion_now = pm.cohesion_law(s1_hist_new, c0, c1)
K_ratio = conditional(gt(s_v, 0), s_h / max_value(s_v, 1e-300), 0)

midpoint = [[1.0 / 3.0, 1.0 / 3.0]]
expressions = [(rho_new, midpoint), (Ex_new, midpoint), (Ey_new, midpoint),
               (clamped, midpoint), (s1_hist_new, midpoint),
               (cohesion, midpoint), (K_ratio, midpoint), (cohesion_now, midpoint)]
