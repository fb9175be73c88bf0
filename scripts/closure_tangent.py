#!/usr/bin/env python3
"""The body-level question of issue 14 (docs/orthotropic_closure.md): the
consistent tangent D = d sigma / d eps of a cell whose moduli follow its own
stress, and whether it stays positive definite.

    /usr/bin/python3 scripts/closure_tangent.py [--material FILE] [--check]

With the moduli as functions of the stress, the filling's closure is a
nonlinear elastic law sigma(eps) defined cell by cell by the fixed point
sigma = C(E(sigma)) eps (unique at fixed strain: closure_single_cell.py).
Differentiating it,

    d sigma = C d eps + sum_i (dC/d ln E_i eps) d ln E_i,
    d ln E_i = -(p_i / s_i) d sigma_ii          (s_i the stress E_i follows)

so (I + A) d sigma = C d eps and D = (I + A)^-1 C. The body's equilibrium
with this law has a unique solution, and Newton on it a positive definite
tangent, if sym(D) is positive definite in every cell (Hill's condition;
sufficient, not necessary). The script derives D in closed form for both
closures (isotropic: E of the mean stress; orthotropic: Ex of s_h, Ey of
s_v, with or without the clamp acting), checks it against finite
differences of the locally solved law, and tabulates the smallest
eigenvalue of sym(D) (relative to the largest) over the strain ratio and
the shear. --check exits non-zero if the closed form and the finite
differences differ by more than 1e-5 (relative), if the homogeneity
D eps = sigma / (1 - p) fails on the unfloored branch, or if D is positive
(real positive eigenvalues) anywhere but where the derivation says it is
not: the published orthotropic closure's cells floored in one direction
with p / (1 - nu^2 Ey/Ex) > 1 (a ctest).

Closures: "isotropic" (E of the mean stress), "orthotropic" (the published
Ex = E(s_h), Ey = E(s_v)) and "stress_ratio" (the well-posed replacement of
issue 14: sqrt(Ex Ey) = E of the mean stress, Ey/Ex = R^tanh(p ln(s_v/s_h)
/ ln R), forms/material_laws.py).

The functions are also used by closure_cells.py on a run's cells.
"""
import argparse
import math
import pathlib
import sys
import tomllib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent


class Laws:
    """The powder laws of docs/model.md section 3, floors included."""

    def __init__(self, material):
        d, e = material["density"], material["modulus"]
        self.a, self.b, self.rho0, self.s_min = d["a"], d["b"], d["rho0"], d["s_min"]
        self.A, self.B, self.E0 = e["a"], e["b"], e["E0"]
        self.nu = material["elasticity"]["nu"]
        self.p = self.B * self.a  # d ln E / d ln s on the unfloored branch

    def modulus(self, s):
        rho = max(self.a * math.log(max(s, self.s_min)) + self.b, self.rho0)
        return max(self.A * math.exp(self.B * rho), self.E0)

    def slope(self, s):
        """p(s) = d ln E / d ln s: B a on the unfloored branch, 0 where a
        floor binds (density, modulus or s_min)."""
        if s <= self.s_min or self.a * math.log(s) + self.b <= self.rho0:
            return 0.0
        if self.A * math.exp(self.B * (self.a * math.log(s) + self.b)) <= self.E0:
            return 0.0
        return self.p


def stiffness(Ex, Ey, nu, plane_strain):
    """The 3x3 Voigt stiffness (eps_xx, eps_yy, gamma_xy) of
    forms/powder_mechanics.py (plane strain with Ez = Ex, nu_xz = nu_yz = nu)."""
    G = Ex * Ey / (Ex + Ey + 2 * nu * Ey)
    if not plane_strain:
        d = 1 - nu * nu * Ey / Ex
        return np.array([[Ex / d, nu * Ey / d, 0], [nu * Ey / d, Ey / d, 0], [0, 0, G]])
    a, b, c = (1 - nu * nu) / Ex, -nu * (1 + nu) / Ex, 1 / Ey - nu * nu / Ex
    det = a * c - b * b
    return np.array([[c / det, -b / det, 0], [-b / det, a / det, 0], [0, 0, G]])


def dC_dlnE(Ex, Ey, nu, plane_strain):
    """(dC/d ln Ex, dC/d ln Ey), in closed form for the normal block (C is
    homogeneous of degree 1: the two sum to C) and the shear modulus."""
    G = Ex * Ey / (Ex + Ey + 2 * nu * Ey)
    # d ln G / d ln Ex = (Ey + 2 nu Ey) / (Ex + Ey + 2 nu Ey); the rest is 1 - that.
    gx = (Ey + 2 * nu * Ey) / (Ex + Ey + 2 * nu * Ey)
    C = stiffness(Ex, Ey, nu, plane_strain)
    r = Ey / Ex
    if not plane_strain:
        d = 1 - nu * nu * r
        # C_n = N / d, N = [[Ex, nu Ey], [nu Ey, Ey]], d = 1 - nu^2 r:
        # dC_n/d ln Ey = (dN/d ln Ey) / d + C_n nu^2 r / d.
        Cy = np.array([[0.0, nu * Ey, 0], [nu * Ey, Ey, 0], [0, 0, 0]]) / d
        Cy[:2, :2] += C[:2, :2] * nu * nu * r / d
    else:
        # Compliance S = [[a, b], [b, c]]: dS/d ln Ey = [[0, 0], [0, -1/Ey]];
        # dC_n = -C_n dS C_n.
        Cn = C[:2, :2]
        dS = np.array([[0.0, 0.0], [0.0, -1.0 / Ey]])
        Cy = np.zeros((3, 3))
        Cy[:2, :2] = -Cn @ dS @ Cn
    Cy[2, 2] = (1 - gx) * G
    Cx = C - Cy
    Cx[2, 2] = gx * G
    return Cx, Cy


def closure_moduli(laws, sigma, closure, max_anisotropy=math.inf):
    """(Ex, Ey) the closure gives for the stress sigma (Voigt, tension +):
    forms/material_laws.py (the clamp about the geometric mean)."""
    s_h, s_v = -sigma[0], -sigma[1]
    if closure == "isotropic":
        E = laws.modulus(0.5 * (s_h + s_v))
        return E, E, False
    if closure == "stress_ratio":
        E = laws.modulus(0.5 * (s_h + s_v))
        t = ratio_anisotropy(laws, s_h, s_v, max_anisotropy)[0]
        return E * math.exp(-t / 2), E * math.exp(t / 2), False
    Ex, Ey = laws.modulus(s_h), laws.modulus(s_v)
    R = max_anisotropy
    if Ey / Ex > R or Ey / Ex < 1 / R:
        g = math.sqrt(Ex * Ey)
        k = math.sqrt(R) if Ey > Ex else 1 / math.sqrt(R)
        return g / k, g * k, True
    return Ex, Ey, False


def ratio_anisotropy(laws, s_h, s_v, max_anisotropy):
    """The stress-ratio closure's t = ln(Ey/Ex) = ln R tanh(p ln(s_v/s_h) / ln R)
    (forms/material_laws.py) and S = dt / d ln(s_v/s_h): the published
    closure's t = p ln(s_v/s_h) on its unfloored branch, saturated smoothly
    at the bound R. A direction in tension saturates it."""
    L = math.log(max_anisotropy)
    if s_h > 0 and s_v > 0:
        z = laws.p * math.log(s_v / s_h) / L
        return L * math.tanh(z), laws.p / math.cosh(z) ** 2
    if s_v > 0:
        return L, 0.0
    if s_h > 0:
        return -L, 0.0
    return 0.0, 0.0


def tangent(laws, eps, Ex, Ey, closure, plane_strain, clamped=False, max_anisotropy=math.inf):
    """D = (I + A)^-1 C at the converged state (Ex, Ey) of strain eps (the
    closed form of the module docstring)."""
    nu = laws.nu
    C = stiffness(Ex, Ey, nu, plane_strain)
    sigma = C @ eps
    s_h, s_v = -sigma[0], -sigma[1]
    Cx, Cy = dC_dlnE(Ex, Ey, nu, plane_strain)
    # d ln Ex, d ln Ey as rows acting on d sigma: d ln E_i = -(p_i / s_i) d sigma_ii.
    if closure in ("isotropic", "stress_ratio"):
        s = 0.5 * (s_h + s_v)
        row = -laws.slope(s) / (2 * s) * np.array([1.0, 1.0, 0.0]) if s > 0 else np.zeros(3)
        dlnEx = dlnEy = row
        if closure == "stress_ratio":  # dt = S (d ln s_v - d ln s_h)
            S = ratio_anisotropy(laws, s_h, s_v, max_anisotropy)[1]
            dt = S * np.array([1.0 / s_h, -1.0 / s_v, 0.0]) if S > 0 else np.zeros(3)
            dlnEx, dlnEy = row - dt / 2, row + dt / 2
    else:
        rh = -laws.slope(s_h) / s_h * np.array([1.0, 0, 0]) if s_h > 0 else np.zeros(3)
        rv = -laws.slope(s_v) / s_v * np.array([0, 1.0, 0]) if s_v > 0 else np.zeros(3)
        if clamped:  # the ratio is held: both follow the geometric mean
            dlnEx = dlnEy = 0.5 * (rh + rv)
        else:
            dlnEx, dlnEy = rh, rv
    # d sigma = C d eps + (Cx eps) d ln Ex + (Cy eps) d ln Ey
    M = np.outer(Cx @ eps, dlnEx) + np.outer(Cy @ eps, dlnEy)
    return np.linalg.solve(np.eye(3) - M, C), sigma


def solve_closure(laws, eps, closure, plane_strain, max_anisotropy=math.inf, x0=None):
    """The cell's moduli at fixed strain eps: the fixed point of the closure,
    by Newton on x = ln(Ex, Ey) with a finite-difference Jacobian."""
    x = np.array([math.log(5e6)] * 2) if x0 is None else np.array(x0, float)

    def residual(x):
        s = stiffness(math.exp(x[0]), math.exp(x[1]), laws.nu, plane_strain) @ eps
        Ex, Ey, _ = closure_moduli(laws, s, closure, max_anisotropy)
        return np.array([math.log(Ex), math.log(Ey)]) - x

    for _ in range(200):
        R = residual(x)
        if np.max(np.abs(R)) < 1e-13:
            break
        J = np.empty((2, 2))
        for j in range(2):
            h = np.zeros(2)
            h[j] = 1e-7
            J[:, j] = (residual(x + h) - residual(x - h)) / 2e-7
        dx = np.linalg.solve(J, -R)
        x = x + dx * min(1.0, 1.0 / max(np.max(np.abs(dx)), 1e-300))
    Ex, Ey = math.exp(x[0]), math.exp(x[1])
    s = stiffness(Ex, Ey, laws.nu, plane_strain) @ eps
    return Ex, Ey, closure_moduli(laws, s, closure, max_anisotropy)[2]


def monotonicity(D):
    """Smallest eigenvalue of sym(D) over the largest: < 0 where Hill's
    condition fails (a strain increment does negative work)."""
    ev = np.linalg.eigvalsh(0.5 * (D + D.T))
    return ev[0] / ev[-1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--material", default=str(ROOT / "cases" / "materials" / "flour.toml"))
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    with open(args.material, "rb") as f:
        laws = Laws(tomllib.load(f))
    failures = []
    s_v = 1e4  # Pa: a converged state is built from its stress (the laws are explicit in it)
    print("| closure | formulation | s_v (Pa) | K = s_h/s_v | tau/s_v | Ey/Ex | lambda_min/lambda_max of sym(D) | eigenvalues of D real, > 0 | FD error |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for closure in ("isotropic", "orthotropic", "stress_ratio"):
        for plane_strain in (False, True):
            name = "plane strain" if plane_strain else "plane stress"
            # The stress-ratio closure's bound: below the plane-strain law's
            # positive-definiteness limit 3.9 there.
            R = (3.5 if plane_strain else 5.0) if closure == "stress_ratio" else math.inf
            # The last two are floored in one direction: s_h = 200 Pa or
            # 100 Pa, below the density floor's stress (256 Pa).
            for sv, K in [(s_v, K) for K in (1.0, 0.6, 0.4, 0.3, 0.2, 0.1)] + [(1e3, 0.2), (s_v, 0.01)]:
                for g in (0.0, 0.1, 0.3):
                    sigma = np.array([-K * sv, -sv, g * sv])
                    Ex, Ey, cl = closure_moduli(laws, sigma, closure, R)
                    if plane_strain and laws.nu ** 2 * Ey / Ex >= (1 - laws.nu) / 2:
                        continue  # beyond the plane-strain law's positive definiteness
                    eps = np.linalg.solve(stiffness(Ex, Ey, laws.nu, plane_strain), sigma)
                    D, _ = tangent(laws, eps, Ex, Ey, closure, plane_strain, cl, R)
                    # Finite differences of the law solved locally at eps +- h.
                    Dfd = np.empty((3, 3))
                    for j in range(3):
                        h = np.zeros(3)
                        h[j] = 1e-6 * np.max(np.abs(eps))
                        sp = []
                        for sgn in (1, -1):
                            e = eps + sgn * h
                            Exh, Eyh, _ = solve_closure(laws, e, closure, plane_strain, R,
                                                        x0=(math.log(Ex), math.log(Ey)))
                            sp.append(stiffness(Exh, Eyh, laws.nu, plane_strain) @ e)
                        Dfd[:, j] = (sp[0] - sp[1]) / (2 * h[j])
                    err = np.max(np.abs(D - Dfd)) / np.max(np.abs(D))
                    if err > 1e-5:
                        failures.append(f"{closure}, {name}, s_v {sv}, K {K}, tau {g}: FD error {err:.1e}")
                    # Homogeneity on the unfloored branch: D eps = sigma / (1 - p).
                    if all(laws.slope(s) > 0 for s in (-sigma[0], -sigma[1])):
                        hom = np.max(np.abs(D @ eps - sigma / (1 - laws.p))) / np.max(np.abs(sigma))
                        if hom > 1e-8:
                            failures.append(f"{closure}, {name}, K {K}, tau {g}: D eps "
                                            f"!= sigma/(1-p) ({hom:.1e})")
                    ev = np.linalg.eigvals(D)
                    positive = bool(np.all(np.abs(ev.imag) < 1e-9 * np.max(np.abs(ev)))
                                    and np.all(ev.real > 0))
                    # The derivation: only the published orthotropic closure,
                    # and only where one direction is floored (loop gain
                    # p / (1 - nu^2 r) > 1), has a tangent that is not positive.
                    floored_one = min(-sigma[0], -sigma[1]) < math.exp((laws.rho0 - laws.b) / laws.a)
                    # The gain p d ln s_v / d ln Ey at fixed strain (plane
                    # stress: p / (1 - nu^2 r)); below 0 the law itself is lost.
                    gain = laws.p * (dC_dlnE(Ex, Ey, laws.nu, plane_strain)[1] @ eps)[1] / sigma[1]
                    expect = not (closure == "orthotropic" and floored_one
                                  and (gain > 1 or gain < 0))
                    if positive != expect:
                        failures.append(f"{closure}, {name}, s_v {sv}, K {K}, tau {g}: D "
                                        f"{'positive' if positive else 'not positive'}, "
                                        f"the derivation says {'positive' if expect else 'not'}")
                    print(f"| {closure} | {name} | {sv:.0f} | {K:.2f} | {g:.1f} | {Ey / Ex:.2f} | "
                          f"{monotonicity(D):+.3f} | {'yes' if positive else 'no'} | {err:.1e} |")
    for f in failures:
        print("FAILED:", f)
    if args.check and failures:
        sys.exit(1)


if __name__ == "__main__":
    main()
