#!/usr/bin/env python3
"""The stress-induced orthotropic closure in one cell at fixed strain
(issue 14, docs/orthotropic_closure.md): Ex = E(rho(s_h)), Ey = E(rho(s_v))
with the stress of the cell's own (Ex, Ey), as the filling's fixed point
iterates it.

    /usr/bin/python3 scripts/closure_single_cell.py [--material FILE] [--check]

For each formulation and strain ratio q = eps_xx / eps_yy it finds the
fixed point of the map, counts them on a fine grid (uniqueness), measures
the map's Jacobian at it by finite differences and compares its eigenvalues
with the derivation's {p, p w} (p = d ln E / d ln s of the composed laws, w
the share of sigma_xx that comes from eps_xx), and iterates the plain fixed
point from isotropy: it must converge where p |w| < 1 and not where
p |w| > 1. --check exits non-zero if any of that fails (a ctest).
"""
import argparse
import math
import pathlib
import sys
import tomllib

from closure_tangent import Laws  # the powder laws, floors included (same directory)

ROOT = pathlib.Path(__file__).resolve().parent.parent


def stress(Ex, Ey, nu, ex, ey, plane_strain):
    """(sigma_xx, sigma_yy) of the orthotropic law at strain (ex, ey)
    (docs/model.md section 4; plane strain with Ez = Ex, nu_xz = nu_yz = nu)."""
    if not plane_strain:
        d = 1 - nu * nu * Ey / Ex
        return (Ex * ex + nu * Ey * ey) / d, Ey * (nu * ex + ey) / d
    a, b, c = (1 - nu * nu) / Ex, -nu * (1 + nu) / Ex, 1 / Ey - nu * nu / Ex
    det = a * c - b * b
    return (c * ex - b * ey) / det, (-b * ex + a * ey) / det


def closure_map(laws, ex, ey, plane_strain):
    """T(x, y) in log moduli: (ln E(rho(s_h)), ln E(rho(s_v))), s = -sigma."""

    def T(x, y):
        sxx, syy = stress(math.exp(x), math.exp(y), laws.nu, ex, ey, plane_strain)
        return math.log(laws.modulus(-sxx)), math.log(laws.modulus(-syy))

    return T


def share_w(laws, r, q, plane_strain):
    """The derivation's closed form of w = d ln(s_v / s_h) / d ln r at fixed
    strain, the share of sigma_xx that comes from eps_xx (the anisotropy
    mode's slope is p w)."""
    nu = laws.nu
    if not plane_strain:
        return q / (q + nu * r)
    return q / (q * (1 - nu * nu * r) + nu * (1 + nu) * r)


def fixed_point(T, x0=math.log(5e6), y0=None):
    """Plain iteration from (x0, y0) (default: isotropy, y0 = x0): the
    converged (x, y), or None."""
    x, y = x0, x0 if y0 is None else y0
    for _ in range(2000):
        xn, yn = T(x, y)
        if not (math.isfinite(xn) and math.isfinite(yn)):
            return None
        if abs(xn - x) + abs(yn - y) < 1e-11:
            return xn, yn
        x, y = xn, yn
        if abs(y - x) > 50:
            return None
    return None


def anisotropy_fixed_points(T, x, lo=-6.0, hi=6.0, n=24001):
    """The zeros of G(t) - t on a grid of t = ln(Ey/Ex), with the scale x held:
    the anisotropy's fixed points (the scale mode contracts on its own)."""
    zeros, prev = [], None
    for i in range(n):
        t = lo + (hi - lo) * i / (n - 1)
        try:
            xn, yn = T(x, x + t)
        except (ValueError, ZeroDivisionError):
            prev = None
            continue
        f = (yn - xn) - t
        if prev is not None and (f == 0 or (f > 0) != (prev[1] > 0)):
            zeros.append(t)
        prev = (t, f)
    return zeros


def jacobian(T, x, y, h=1e-6):
    fx1, fx0 = T(x + h, y), T(x - h, y)
    fy1, fy0 = T(x, y + h), T(x, y - h)
    return [[(fx1[0] - fx0[0]) / (2 * h), (fy1[0] - fy0[0]) / (2 * h)],
            [(fx1[1] - fx0[1]) / (2 * h), (fy1[1] - fy0[1]) / (2 * h)]]


def eigenvalues(J):
    tr, det = J[0][0] + J[1][1], J[0][0] * J[1][1] - J[0][1] * J[1][0]
    disc = tr * tr / 4 - det
    if disc < 0:
        return None
    return sorted([tr / 2 - math.sqrt(disc), tr / 2 + math.sqrt(disc)])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--material", default=str(ROOT / "cases" / "materials" / "flour.toml"))
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    with open(args.material, "rb") as f:
        laws = Laws(tomllib.load(f))
    print(f"p = d ln E / d ln s = {laws.p:.4f}, nu = {laws.nu}")
    print("| formulation | q = eps_xx/eps_yy | K = s_h/s_v | Ey/Ex | fixed points | eigenvalues (FD) | p, p w (derived) | plain iteration near it |")
    print("|---|---|---|---|---|---|---|---|")
    failures = []
    ey = -1e-3  # vertical compression; the stress level follows from the laws
    for plane_strain in (False, True):
        name = "plane strain" if plane_strain else "plane stress"
        for q in (0.5, 0.25, 0.0, -0.2, -0.4, -0.5, -0.6, -0.65, -0.7, -0.75, -0.8, -1.0):
            T = closure_map(laws, q * ey, ey, plane_strain)
            # The fixed point: a first scale at isotropy, then the zeros of
            # G(t) - t counted on a grid (uniqueness), then polished below.
            x = math.log(5e6)
            for _ in range(200):
                x = 0.5 * (x + sum(T(x, x)) / 2)
            zeros = anisotropy_fixed_points(T, x)
            if len(zeros) != 1:
                failures.append(f"{name}, q = {q}: {len(zeros)} anisotropy fixed points")
                print(f"| {name} | {q} | | | {len(zeros)} | | | |")
                continue
            # Polish the 2D fixed point: alternate the scale and the anisotropy.
            t = zeros[0]
            for _ in range(200):
                xn, yn = T(x, x + t)
                x = xn
                lo_t, hi_t = t - 1e-2, t + 1e-2
                for _ in range(80):
                    mid = 0.5 * (lo_t + hi_t)
                    a_, b_ = T(x, x + mid)
                    if (b_ - a_) - mid > 0:
                        lo_t = mid
                    else:
                        hi_t = mid
                t = 0.5 * (lo_t + hi_t)
            y = x + t
            sxx, syy = stress(math.exp(x), math.exp(y), laws.nu, q * ey, ey, plane_strain)
            K, r = sxx / syy, math.exp(t)
            ev = eigenvalues(jacobian(T, x, y))
            w = share_w(laws, r, q, plane_strain)
            derived = sorted([laws.p, laws.p * w])
            floored = min(-sxx, -syy) < math.exp((laws.rho0 - laws.b) / laws.a)
            ok_ev = ev is not None and all(abs(e - d) < 1e-4 for e, d in zip(ev, derived))
            if not floored and not ok_ev:
                failures.append(f"{name}, q = {q}: eigenvalues {ev} against {derived}")
            # Local stability: from the fixed point disturbed by 1 % in Ey/Ex.
            near = fixed_point(T, x, y + 0.01)
            converges = near is not None and abs(near[1] - near[0] - t) < 1e-6
            stable = laws.p * abs(w) < 1
            if not floored and abs(laws.p * abs(w) - 1) > 0.02 and converges != stable:
                failures.append(f"{name}, q = {q}: p|w| = {laws.p * abs(w):.3f} but the plain "
                                f"iteration {'converges' if converges else 'does not converge'}")
            iso = fixed_point(T)
            from_isotropy = iso is not None and abs(iso[1] - iso[0] - t) < 1e-6
            evs = "complex" if ev is None else f"{ev[0]:+.4f}, {ev[1]:+.4f}"
            print(f"| {name} | {q:+.2f} | {K:.3f} | {r:.3f} | 1 | {evs} | "
                  f"{derived[0]:+.4f}, {derived[1]:+.4f} | "
                  f"{'converges' if converges else 'diverges'}"
                  f"{'' if from_isotropy == converges else (', and from isotropy' if from_isotropy else ', not from isotropy')}"
                  f"{' (floored)' if floored else ''} |")
    for f in failures:
        print("FAILED:", f)
    if args.check and failures:
        sys.exit(1)


if __name__ == "__main__":
    main()
