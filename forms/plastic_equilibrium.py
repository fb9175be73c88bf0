# Elastoplastic equilibrium of the powder in the hopper ([model] material =
# "mohr_coulomb"): the forms of equilibrium.py with the stress of the
# Mohr-Coulomb return mapping in place of the elastic law.
#
# The return mapping (src/plasticity/mohr_coulomb.h) runs in C++ per material
# point (src/plasticity/material_points.h); its stress and consistent tangent
# reach these forms as COEFFICIENTS, written before every assembly. Ordering
# and storage as in forms/plasticity.py (tension positive):
#   stress  s = (s_xx, s_yy, s_zz, s_xy); strain (e_xx, e_yy, 0, gamma_xy)
#   tangent C[i][j] = d s_i / d e_j, 16 components, row major
#   P1: DG0 state, one point per cell; P2: DG1 state read at the 3 points of
#   the degree-2 rule (the cell integrals use exactly that rule).
# Plane strain only (sigma_zz is a principal stress of the state).
#
# The Nitsche wall terms are those of powder_mechanics.py with
#   sigma(u) -> the returned stress s (on a wall facet: the DG0 value for P1,
#               the linear field through the three points for P2, which is
#               exact wherever the cell is elastic),
#   sigma(v) -> C e(v), the stress variation of the consistent tangent
#               (as dolfinx_contact does for nonlinear materials).
# The Jacobian is the Gateaux derivative along u with s varying as C e(du);
# the variation of C itself in the theta term is left out, so Newton is exact
# for nitsche_theta = 0 and wherever the wall cells are elastic.
#
# Declared for FFCx (names as in equilibrium.py, so the driver binds both
# alike): F_p{k}, J_p{k}, wall_{straight,converging}_f{x,y}_p{k},
# wall_pressure_cell_p{k}, wall_shear_cell_p{k}; load_p{k}, the self
# weight alone (the reference of Newton's relative tolerance: F(0) is not
# the load when the stress is a state); and limit_internal_p{k},
# limit_stiffness_p{k}, the operators of the discrete static limit.

from ufl import (Coefficient, Constant, FiniteElement, TestFunction,
                 TrialFunction, VectorElement, as_matrix, as_tensor, as_vector,
                 derivative, dot, grad, inner, sym, dx as dx_, ds as ds_, FacetNormal,
                 triangle)
import powder_mechanics as pm

cell = triangle
DG0 = FiniteElement("Discontinuous Lagrange", cell, 0)
Ex = Coefficient(DG0)       # Young's modulus (the Nitsche scale only)
Ey = Coefficient(DG0)
rho = Coefficient(DG0)      # bulk density (kg/m^3)

g = Constant(cell)
gamma0 = Constant(cell)
theta = Constant(cell)
mu = Constant(cell)
adhesion = Constant(cell)
wall_law = Constant(cell)
n = FacetNormal(cell)
q = TestFunction(DG0)


def tensor_of(s4):
    """In-plane 2x2 tensor of a (xx, yy, zz, xy) stress vector."""
    return as_tensor([[s4[0], s4[3]], [s4[3], s4[1]]])


strain4 = pm.strain4


def forms_of_degree(k):
    V = VectorElement("Lagrange", cell, k)
    S, Ct = pm.point_state_elements(cell, k)
    u = Coefficient(V)
    s = Coefficient(S)
    ct = Coefficient(Ct)
    v = TestFunction(V)
    du = TrialFunction(V)
    C = as_matrix([[ct[4 * i + j] for j in range(4)] for i in range(4)])

    def sigma(w):
        # The stress at u is the returned one; any other argument is a
        # variation (test or trial function), mapped by the tangent.
        return tensor_of(s) if w is u else tensor_of(dot(C, strain4(w)))

    dx = dx_(pm.ACTIVE, metadata={"quadrature_degree": 1 if k == 1 else 2})
    dx_load = dx_(pm.ACTIVE, metadata={"quadrature_degree": k})
    ds_straight = ds_(pm.WALL_STRAIGHT, degree=2 * k)
    ds_converging = ds_(pm.WALL_CONVERGING, degree=2 * k)
    ds_wall = ds_straight + ds_converging
    gamma = pm.nitsche_parameter(gamma0, Ex, Ey, cell)
    # (equilibrium_residual's two integrals, each with its own rule)
    F = (inner(sigma(u), sym(grad(v))) * dx
         - dot(pm.body_force(rho, g), v) * dx_load
         + pm.nitsche_wall_residual(u, v, sigma, n, gamma, theta, mu, adhesion,
                                    wall_law, ds_wall))
    J = derivative(F, u, du) + derivative(F, s, dot(C, strain4(du)))
    return {f"u_p{k}": u, f"stress_p{k}": s, f"tangent_p{k}": ct,
            f"F_p{k}": F, f"J_p{k}": J,
            f"load_p{k}": dot(pm.body_force(rho, g), v) * dx_load,
            # The discrete static limit (src/plasticity/static_limit.h): the
            # powder's internal virtual work for any point stress s, and the
            # same cells' stiffness for any point "tangent" C (its normal
            # equations). No load and no wall terms: its walls are cone
            # constraints on wall tractions.
            f"limit_internal_p{k}": inner(tensor_of(s), sym(grad(v))) * dx,
            f"limit_stiffness_p{k}": dot(strain4(v), dot(C, strain4(du))) * dx,
            **pm.wall_functionals(u, sigma, n, gamma, mu, adhesion, wall_law, q,
                                  ds_straight, ds_converging, k)}


_p1 = forms_of_degree(1)
_p2 = forms_of_degree(2)
globals().update(_p1)
globals().update(_p2)

forms = [f for name, f in {**_p1, **_p2}.items()
         if name.startswith(("F_", "J_", "wall_", "load_", "limit_"))]
