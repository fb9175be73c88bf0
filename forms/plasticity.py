# Plane-strain Mohr-Coulomb elastoplasticity: the forms of the FE solver
# (src/plasticity/plastic_problem.cpp).
#
# The return mapping (src/plasticity/mohr_coulomb.h) runs in C++ per material
# point; here the stress and its consistent tangent are COEFFICIENTS that the
# C++ code writes before each assembly. Component ordering as in
# mohr_coulomb.h, tension positive:
#   stress  s = (s_xx, s_yy, s_zz, s_xy)
#   strain  e = (e_xx, e_yy, e_zz = 0, gamma_xy)   plane strain
#   tangent C[i][j] = d s_i / d e_j, stored row major as 16 components.
#
# Unknown: the displacement u, Lagrange P1 or P2 (both compiled, suffixes
# _p1 / _p2 as in equilibrium.py).
#
# Material points (state storage):
#   P1  the strain is constant per triangle: one point per cell (the
#       midpoint); the state is a DG0 field (stress: 4 components, tangent:
#       16 components); the forms integrate it exactly.
#   P2  three points per triangle, those of the degree-2 rule that FFCx uses
#       for dx(metadata={"quadrature_degree": 2}) (basix's default rule,
#       read here from basix so the expression points are the form's points).
#       FFCx 0.5 compiles a "Quadrature" element, but DOLFINx 0.5.2 C++ cannot
#       build a function space on it (its ufcx element has basix_family = -1
#       and libdolfinx 0.5.2 has no quadrature-element code path), so the
#       state is stored as a DG1 field whose values AT THE THREE POINTS are
#       the point values (nodal values = V^-1 point values, V_qj = phi_j(X_q),
#       set by the C++ code). The degree-2 rule evaluates the DG1 field only at
#       those points, so the forms read exactly the point values.
#
# Loads: self weight (unit weight "gamma_w", N/m^3, along -y; the load factor
# multiplies it in C++) and a uniform pressure "pressure" (Pa, compressive
# positive) on the exterior facets tagged LOAD = 1.
#
# Declared for FFCx:
#   F_p{k}      residual  int s . e(v) dx + int gamma_w v_y dx + int p n.v ds(1)
#   J_p{k}      Jacobian  int e(v) . (C e(du)) dx   (non-symmetric if psi != phi)
#   Fext_p{k}   the external load alone (its norm scales the tolerance)
#   Jel_p{k}    the plane-strain elastic stiffness from E, nu (UFL): the
#               independent reference of the elastic-limit test
#   strain_p{k} expression: e(u) at the material points (4 components each)
#   volume      int 1 dx (to check a mesh)

import basix
import powder_mechanics as pm
from ufl import (Coefficient, Constant, FiniteElement, TestFunction,
                 TrialFunction, VectorElement, as_matrix, as_vector, dot, grad,
                 sym, FacetNormal, dx as dx_, ds as ds_, triangle)

cell = triangle
LOAD = 1                     # facet tag of the pressure load (C++ agrees)
gamma_w = Constant(cell)     # unit weight x load factor (N/m^3), along -y
pressure = Constant(cell)    # uniform pressure on ds(LOAD) (Pa, compression +)
E = Constant(cell)           # Young's modulus (only in Jel, the elastic check)
nu = Constant(cell)          # Poisson's ratio (only in Jel)
n = FacetNormal(cell)


strain4 = pm.strain4


def forms_of_degree(k):
    V = VectorElement("Lagrange", cell, k)
    # P1: DG0 state and a rule of degree 1 (exact for DG0 x constant strain);
    # P2: DG1 state read at the three points of the degree-2 rule.
    qdeg = 1 if k == 1 else 2
    S, Ct = pm.point_state_elements(cell, k)
    u = Coefficient(V)
    s = Coefficient(S)       # stress at the points (returned)
    ct = Coefficient(Ct)     # consistent tangent at the points
    v = TestFunction(V)
    du = TrialFunction(V)
    C = as_matrix([[ct[4 * i + j] for j in range(4)] for i in range(4)])
    dxq = dx_(metadata={"quadrature_degree": qdeg})
    dxl = dx_(metadata={"quadrature_degree": k})
    # external virtual work: body force (0, -gamma_w) and traction -p n
    ext = -gamma_w * v[1] * dxl - pressure * dot(n, v) * ds_(LOAD)
    F = dot(s, strain4(v)) * dxq - ext
    J = dot(strain4(v), dot(C, strain4(du))) * dxq
    # Independent reference for the elastic limit: the plane-strain
    # isotropic stiffness written out here, not taken from the C++ code.
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    Cel = as_matrix([[lam + 2 * mu, lam, lam, 0], [lam, lam + 2 * mu, lam, 0],
                     [lam, lam, lam + 2 * mu, 0], [0, 0, 0, mu]])
    Jel = dot(strain4(v), dot(Cel, strain4(du))) * dxq
    return {f"u_p{k}": u, f"stress_p{k}": s, f"tangent_p{k}": ct,
            f"F_p{k}": F, f"J_p{k}": J, f"Fext_p{k}": ext, f"Jel_p{k}": Jel,
            f"strain_p{k}": strain4(u)}


_p1 = forms_of_degree(1)
_p2 = forms_of_degree(2)
globals().update(_p1)
globals().update(_p2)
volume = Constant(cell) * dx_   # (a functional; the constant is 1 in C++)

forms = [F_p1, J_p1, Fext_p1, Jel_p1, F_p2, J_p2, Fext_p2, Jel_p2, volume]

# Points of the degree-2 rule FFCx uses for the P2 forms (basix's default
# for a triangle), and the midpoint for P1.
_points2, _ = basix.make_quadrature(basix.CellType.triangle, 2)
points_p2 = [[float(p[0]), float(p[1])] for p in _points2]
midpoint = [[1.0 / 3.0, 1.0 / 3.0]]
expressions = [(strain_p1, midpoint), (strain_p2, points_p2)]
