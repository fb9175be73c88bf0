#!/usr/bin/env python3
"""The factor of safety of a run's first round by static limit analysis: an
independent route to the F that `hopper`'s strength-reduction search finds
by Newton (docs/numerics.md, "An independent F: the discrete static limit").

The search looks for the largest F at which the elastoplastic body with the
strength c/F, tan(phi)/F still has an equilibrium with the gate open. For
associated flow that equilibrium is the one of the discrete static problem

    max lambda  such that  B^T sigma = lambda f + (wall tractions),
                           sigma at every material point inside the yield cone,

with the same P2 displacement space, the same three-point rule (the yield is
imposed where the FE imposes it), the same density and cohesion per cell;
F is where lambda(F) = 1. This is a second-order cone program, solved here
by CVXOPT's interior-point method (no load steps, no Newton, no path): so it
says whether a search's F is the limit of the discrete problem or where its
Newton stopped short. In plane strain with psi = phi the admissible in-plane
stresses are the Mohr-Coulomb cone
    sqrt((sxx - syy)^2 + 4 sxy^2) <= 2 c cos(phi) - (sxx + syy) sin(phi),
whatever sigma_zz (the intermediate principal stress); its apex is the
tension cut-off at the apex.

Walls: "fixed" (u = 0) drops the wall rows, exactly as the FE's Dirichlet
condition; "slip" (u.n = 0) gives a free normal traction at the wall's
Gauss points; "coulomb" a traction with t_n <= 0 and |t_t| <= a_w - mu t_n at
the FE's three Gauss points per wall edge. The FE imposes them by Nitsche's
method. A cone program is a problem of associated plasticity, so with Coulomb
walls it is the FE's own problem only where the FE's slip is associated too
([walls] flow_rule = "associated": the wall opens by mu |slip|). The physical
wall slips without dilating (the default); that problem has no static
theorem, and its limit is bracketed (Radenkovic 1961, his two theorems with
the wall as an interface whose plastic potential is |t_t|; Drucker 1954 for
Coulomb friction): above by the cone program with the wall's friction,
below by the one with its adhesion alone (frictionless without adhesion).
The boundary parts are recognised by position, as the driver's wedge has
them: the axis at x = 0, the outlet at y = 0, the top at the largest y, the
straight wall at the largest x, every other boundary edge on the converging
wall.

    /usr/bin/python3 bench/static_limit.py RUN_DIR [--walls fixed|slip|coulomb] [--json OUT]
    /usr/bin/python3 bench/static_limit.py --check [--hopper H] [--runs DIR]
    /usr/bin/python3 bench/static_limit.py --bench [--hopper H]

RUN_DIR: a `hopper run` results directory of a collapse case (final_state.csv
and summary.json, with the wall friction, adhesion and gravity; the cells'
density and cohesion at the end of the run, so use a run of one round,
[opening] max_rounds = 1). --check: the shallow bin's walls, a test (exit 1
if the search's F is above the limit, or short of it by more than 3 %; for
the non-dilating wall, outside its bracket by more than that). --bench:
case 1 on M1 (the four walls, both consolidations) and the shallow bin's
critical outlet width, bench/results/static_limit.{md,csv} (about 21 min on one core).
"""
import argparse
import csv
import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

try:
    import cvxopt
    import cvxopt.solvers
except ImportError:
    sys.exit("static_limit.py needs CVXOPT (Debian: apt install python3-cvxopt)")

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"

# The three-point rule of degree 2 (basix's, the one the forms use for P2)
# on the reference triangle, weights summing to 1/2.
QUAD_POINTS = np.array([[1 / 6, 1 / 6], [1 / 6, 2 / 3], [2 / 3, 1 / 6]])
QUAD_WEIGHTS = np.full(3, 1 / 6)
# Gauss-Legendre, 3 points on [0, 1]: the wall rule of degree 4 (2k for P2).
EDGE_POINTS = 0.5 + 0.5 * np.array([-math.sqrt(3 / 5), 0.0, math.sqrt(3 / 5)])
EDGE_WEIGHTS = np.array([5 / 18, 8 / 18, 5 / 18])
SLIP_POINTS = 0.5 + 0.5 * np.array([-1, 1]) / math.sqrt(3)
SLIP_WEIGHTS = np.array([0.5, 0.5])


def p2_basis(xi, eta):
    """P2 shape functions and reference gradients: vertices 0, 1, 2, then the
    midpoints of edges (1, 2), (0, 2), (0, 1)."""
    l = np.array([1 - xi - eta, xi, eta])
    dl = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    N, dN = [], []
    for i in range(3):
        N.append(l[i] * (2 * l[i] - 1))
        dN.append((4 * l[i] - 1) * dl[i])
    for i, j in [(1, 2), (0, 2), (0, 1)]:
        N.append(4 * l[i] * l[j])
        dN.append(4 * (l[i] * dl[j] + l[j] * dl[i]))
    return np.array(N), np.array(dN)


def edge_basis(s):
    """The P2 trace on an edge from node a (s = 0) to node b (s = 1): a, b, midpoint."""
    return np.array([(1 - s) * (1 - 2 * s), s * (2 * s - 1), 4 * s * (1 - s)])


class Hopper:
    """The powder cells of a run (final_state.csv) as a P2 mesh."""

    def __init__(self, run_dir):
        rows = list(csv.DictReader(open(run_dir / "final_state.csv")))
        rows = [r for r in rows if int(r["fallen"]) == 0]
        self.vertices = np.array([[[float(r[f"x{k}"]), float(r[f"y{k}"])] for k in range(3)]
                                  for r in rows])
        self.rho = np.array([float(r["rho"]) for r in rows])
        self.cohesion = np.array([float(r["cohesion"]) for r in rows])
        scale = np.ptp(self.vertices.reshape(-1, 2), axis=0).max()
        self.tol = 1e-7 * scale
        key = lambda p: (round(p[0] / self.tol), round(p[1] / self.tol))
        index, nodes = {}, []

        def node(p):
            k = key(p)
            if k not in index:
                index[k] = len(nodes)
                nodes.append(p)
            return index[k]

        self.cell_nodes = []
        for v in self.vertices:
            ids = [node(v[0]), node(v[1]), node(v[2])]
            ids += [node(0.5 * (v[i] + v[j])) for i, j in [(1, 2), (0, 2), (0, 1)]]
            self.cell_nodes.append(ids)
        self.cell_nodes = np.array(self.cell_nodes)
        self.nodes = np.array(nodes)
        # Boundary edges: those of one cell. (vertex a, vertex b, midpoint)
        count = {}
        for c, ids in enumerate(self.cell_nodes):
            for (i, j), m in zip([(1, 2), (0, 2), (0, 1)], ids[3:]):
                k = tuple(sorted((ids[i], ids[j])))
                count.setdefault(k, []).append((ids[i], ids[j], m, c))
        self.boundary = [e[0] for e in count.values() if len(e) == 1]
        self.xmax = self.nodes[:, 0].max()
        self.ymax = self.nodes[:, 1].max()

    def boundary_part(self, a, b):
        pa, pb = self.nodes[a], self.nodes[b]
        if abs(pa[0]) < self.tol and abs(pb[0]) < self.tol:
            return "symmetry"
        if abs(pa[1]) < self.tol and abs(pb[1]) < self.tol:
            return "outlet"
        if abs(pa[1] - self.ymax) < self.tol and abs(pb[1] - self.ymax) < self.tol:
            return "top"
        if abs(pa[0] - self.xmax) < self.tol and abs(pb[0] - self.xmax) < self.tol:
            return "wall_straight"
        return "wall_converging"


def assemble(h, gravity, walls):
    """The equilibrium matrix [B^T | -(wall tractions)] and the weight f on the
    free dofs, the numbers of material points and wall points, and f on all."""
    n_cells = len(h.cell_nodes)
    n_pts = 3 * n_cells
    rows, cols, vals = [], [], []
    f = np.zeros(2 * len(h.nodes))
    for c, (v, ids) in enumerate(zip(h.vertices, h.cell_nodes)):
        J = np.column_stack([v[1] - v[0], v[2] - v[0]])
        detJ = abs(np.linalg.det(J))
        J_inv = np.linalg.inv(J)
        for q, (pt, w) in enumerate(zip(QUAD_POINTS, QUAD_WEIGHTS)):
            N, dN = p2_basis(*pt)
            grad = dN @ J_inv  # row a: (d/dx, d/dy) of shape function a
            p = 3 * c + q          # stress unknowns 3p .. 3p+2: sxx, syy, sxy
            wq = w * detJ
            for a, node in enumerate(ids):
                gx, gy = grad[a]
                # x row: sxx dN/dx + sxy dN/dy; y row: sxy dN/dx + syy dN/dy
                rows += [2 * node, 2 * node, 2 * node + 1, 2 * node + 1]
                cols += [3 * p, 3 * p + 2, 3 * p + 1, 3 * p + 2]
                vals += [wq * gx, wq * gy, wq * gy, wq * gx]
                f[2 * node + 1] -= wq * h.rho[c] * gravity * N[a]
    fixed = set()
    traction = []  # (node ids (a, b, m), point s, weight*length, n, tangent)
    for a, b, m, c in h.boundary:
        part = h.boundary_part(a, b)
        if part == "symmetry":
            fixed |= {2 * a, 2 * b, 2 * m}
        elif part.startswith("wall"):
            if walls == "fixed":
                fixed |= {2 * a, 2 * a + 1, 2 * b, 2 * b + 1, 2 * m, 2 * m + 1}
                continue
            pa, pb = h.nodes[a], h.nodes[b]
            L = np.linalg.norm(pb - pa)
            tangent = (pb - pa) / L
            normal = np.array([tangent[1], -tangent[0]])
            centroid = h.vertices[c].mean(axis=0)
            if np.dot(normal, 0.5 * (pa + pb) - centroid) < 0:
                normal = -normal  # outward from the powder
            # (A free normal traction at three points per edge would outnumber
            # the two wall rows an edge adds: two Gauss points for "slip".)
            points = EDGE_POINTS if walls == "coulomb" else SLIP_POINTS
            weights = EDGE_WEIGHTS if walls == "coulomb" else SLIP_WEIGHTS
            for s, w in zip(points, weights):
                traction.append(((a, b, m), s, w * L, normal, tangent))
    n_t = 2 * len(traction) if walls == "coulomb" else len(traction)
    for k, (ids, s, wl, normal, tangent) in enumerate(traction):
        Ne = edge_basis(s)
        for node, Na in zip(ids, Ne):
            for d in range(2):
                # - t . v with t = t_n n (+ t_t tangent)
                rows.append(2 * node + d)
                cols.append(3 * n_pts + (2 * k if walls == "coulomb" else k))
                vals.append(-wl * Na * normal[d])
                if walls == "coulomb":
                    rows.append(2 * node + d)
                    cols.append(3 * n_pts + 2 * k + 1)
                    vals.append(-wl * Na * tangent[d])
    A = sp.csr_matrix((vals, (rows, cols)), shape=(2 * len(h.nodes), 3 * n_pts + n_t))
    free = np.array(sorted(set(range(2 * len(h.nodes))) - fixed))
    return A[free], f[free], n_pts, len(traction), f


def sparse_kkt(G, A, n_linear):
    """CVXOPT's KKT systems by a sparse LU (scipy's SuperLU): its own solvers
    for cone programs are dense. With the scaling W (linear block diag(d),
    cone k: beta_k (2 v_k v_k' - J), symmetric), the system is solved in
    CVXOPT's augmented form (as its kkt_ldl, without squaring W):
        [0        A'  G'W^-1] [ux]   [bx      ]
        [A        0   0     ] [uy] = [by      ]
        [W^-1 G   0   -I    ] [w ]   [W^-1 bz ],  w = W uz, returned in z."""
    J = np.diag([1.0, -1.0, -1.0])
    nx, ny, nz = G.shape[1], A.shape[0], G.shape[0]

    def factor(W):
        beta = np.array(W["beta"])
        Jv = np.array([np.array(vk).ravel() for vk in W["v"]]) * np.array([1.0, -1.0, -1.0])
        blocks = [sp.block_diag((2 * Jv[:, :, None] * Jv[:, None, :] - J) / beta[:, None, None],
                                format="csr")]
        if n_linear:
            blocks.insert(0, sp.diags(1.0 / np.array(W["d"]).ravel()))
        W_inv = sp.block_diag(blocks, format="csr")
        WG = W_inv @ G
        K = sp.bmat([[None, A.T, WG.T], [A, None, None], [WG, None, -sp.identity(nz)]],
                    format="csc")
        lu = spla.splu(K)

        def solve(x, y, z):
            rhs = np.concatenate([np.array(x).ravel(), np.array(y).ravel(),
                                  W_inv @ np.array(z).ravel()])
            u = lu.solve(rhs)
            x[:] = cvxopt.matrix(u[:nx])
            y[:] = cvxopt.matrix(u[nx:nx + ny])
            z[:] = cvxopt.matrix(u[nx + ny:])

        return solve

    return factor


class ConeProgramFailed(RuntimeError):
    """A cone program that did not end at its optimum."""


class StaticLimit:
    """The cone program of a run's powder (Hopper) with its walls."""

    def __init__(self, run_dir, walls=None):
        for name in ("summary.json", "final_state.csv"):
            if not (run_dir / name).is_file():
                sys.exit(f"static_limit.py: {run_dir / name}: missing (give a `hopper run` "
                         "results directory of a collapse case)")
        summary = json.loads((run_dir / "summary.json").read_text())
        collapse = summary.get("opening", {}).get("collapse", {})
        if collapse.get("rounds", {}).get("analysed", 1) > 1:
            sys.exit(f"static_limit.py: {run_dir}: {collapse['rounds']['analysed']} rounds were "
                     "analysed; its cells are the last round's, its F the first's: run the "
                     "case with [opening] max_rounds = 1")
        missing = [k for k in ("wall_friction_deg", "wall_adhesion", "gravity") if k not in summary]
        if missing:
            sys.exit(f"static_limit.py: {run_dir / 'summary.json'}: no {', '.join(missing)} "
                     "(written by an older hopper): run the case again")
        self.summary = summary
        self.walls = walls or summary["walls"]
        self.phi = math.radians(summary["end_of_filling"]["plasticity"]["friction_angle_deg"])
        self.mu = math.tan(math.radians(summary["wall_friction_deg"]))
        self.adhesion = summary["wall_adhesion"]
        # A run with [walls] flow_rule = "associated" solves this very problem.
        self.associated_slip = summary.get("wall_flow_rule") == "associated"
        gravity = summary["gravity"]
        self.h = Hopper(run_dir)
        self.A, self.f, self.n_pts, self.n_wall, f_all = assemble(self.h, gravity, self.walls)
        self.weight = -f_all[1::2].sum()
        # Stresses are unknowns in units of this (the order of rho g H).
        self.S = np.average(self.h.rho) * gravity * self.h.ymax

    def describe(self):
        h = self.h
        return (f"{len(h.cell_nodes)} cells, {2 * len(h.nodes)} dofs ({self.A.shape[0]} free), "
                f"{self.n_pts} material points, {self.n_wall} wall points, walls {self.walls}; "
                f"weight {self.weight:.1f} N/m")

    def gravity_factor(self, F, mu):
        """lambda: the largest multiple of the weight the powder with strength
        c/F, tan(phi)/F carries, with wall friction mu (and the seconds it took)."""
        phi_f = math.atan(math.tan(self.phi) / F)
        sphi, cphi = math.sin(phi_f), math.cos(phi_f)
        c_pt = np.repeat(self.h.cohesion / F, 3)
        S, n_pts = self.S, self.n_pts
        n_sig = 3 * n_pts
        # mu = 0 without adhesion: the frictionless unilateral wall, which has
        # no tangential traction at all (|t_t| <= 0 would leave the program no
        # interior point), so its columns go.
        A = self.A
        frictionless = self.walls == "coulomb" and mu == 0 and self.adhesion == 0
        if frictionless:
            keep = np.r_[np.arange(n_sig), n_sig + 2 * np.arange(self.n_wall)]
            A = A[:, keep]
        nx = A.shape[1] + 1
        # Equality: A [sigma; t] S - lambda f = 0.
        Aeq = sp.hstack([A * S, sp.csr_matrix(-self.f.reshape(-1, 1))]).tocoo()
        # G x + s = h: the wall's linear rows first (t_n <= 0, |t_t| <= a_w - mu t_n),
        # then a cone per material point.
        Grows, Gcols, Gvals, hvec = [], [], [], []
        nl = 0
        if self.walls == "coulomb":
            for k in range(self.n_wall):
                if frictionless:
                    rows = [([(n_sig + k, 1.0)], 0.0)]
                else:
                    tn, tt = n_sig + 2 * k, n_sig + 2 * k + 1
                    rows = [([(tn, 1.0)], 0.0), ([(tn, mu), (tt, 1.0)], self.adhesion),
                            ([(tn, mu), (tt, -1.0)], self.adhesion)]
                for coeffs, bound in rows:
                    for col, v in coeffs:
                        Grows.append(nl)
                        Gcols.append(col)
                        Gvals.append(v * S)
                    hvec.append(bound)
                    nl += 1
        r = nl
        for p in range(n_pts):
            sxx, syy, sxy = 3 * p, 3 * p + 1, 3 * p + 2
            Grows += [r, r, r + 1, r + 1, r + 2]
            Gcols += [sxx, syy, sxx, syy, sxy]
            Gvals += [sphi * S, sphi * S, -S, S, -2 * S]
            hvec += [2 * c_pt[p] * cphi, 0.0, 0.0]
            r += 3
        Gs = sp.csr_matrix((Gvals, (Grows, Gcols)), shape=(r, nx))
        cost = cvxopt.matrix(0.0, (nx, 1))
        cost[nx - 1] = -1.0
        cvxopt.solvers.options.update({"show_progress": False, "abstol": 1e-9, "reltol": 1e-9,
                                       "feastol": 1e-9, "maxiters": 200})
        start = time.time()
        try:
            sol = cvxopt.solvers.conelp(
                cost, cvxopt.spmatrix(Gvals, Grows, Gcols, (r, nx)), cvxopt.matrix(hvec),
                {"l": nl, "q": [3] * n_pts, "s": []},
                cvxopt.spmatrix(Aeq.data, Aeq.row, Aeq.col, Aeq.shape),
                cvxopt.matrix(0.0, (Aeq.shape[0], 1)),
                kktsolver=sparse_kkt(Gs, Aeq.tocsr(), nl))
        except (ValueError, ArithmeticError) as e:
            # (CVXOPT's scaling meets a negative square root where the KKT
            # solves have lost their accuracy)
            raise ConeProgramFailed(f"the cone program at F = {F:.5f} failed in CVXOPT: {e}")
        if sol["status"] != "optimal":
            raise ConeProgramFailed(f"the cone program at F = {F:.5f} ended '{sol['status']}' "
                                    "(CVXOPT), not optimal")
        return float(sol["x"][nx - 1]), time.time() - start

    def factor_of_safety(self, mu, tol=1e-4, log=print):
        """F with lambda(F) = 1, by the secant on log lambda against log F
        (lambda falls with F), from F = 1; and every lambda(F) solved."""
        history = []

        def lam(F):
            # The secant needs lambda at some F near the one it asks for: where
            # the interior point fails numerically, 1 % further on does.
            for attempt in range(4):
                try:
                    value, seconds = self.gravity_factor(F, mu)
                    break
                except ConeProgramFailed as e:
                    if attempt == 3:
                        raise
                    log(f"  {e}; F {1.01 * F:.5f} instead")
                    F *= 1.01
            history.append({"F": F, "lambda": value, "seconds": round(seconds, 2)})
            log(f"  F = {F:.5f}: lambda = {value:.5f} ({seconds:.1f} s)")
            return F, value

        F0, l0 = lam(1.0)
        F1, l1 = lam(F0 * l0 ** 0.7)
        for _ in range(12):
            if abs(l1 - 1) < tol:
                break
            slope = (math.log(l1) - math.log(l0)) / (math.log(F1) - math.log(F0))
            F2 = math.exp(math.log(F1) - math.log(l1) / slope)
            F0, l0 = F1, l1
            F1, l1 = lam(F2)
        if not abs(l1 - 1) < tol:
            raise RuntimeError(f"the secant for lambda(F) = 1 did not converge: "
                               f"{[(round(h['F'], 5), round(h['lambda'], 5)) for h in history]}")
        return F1, history

    def limit(self, log=print):
        """The static limit F and its lower end: the same F, except with
        Coulomb walls. The FE's wall slips without dilating, and that
        problem's limit lies between the cone program with the wall's
        friction (F: Radenkovic's first theorem) and the one with the wall's
        adhesion alone, frictionless where it has none (F_lower: his second
        theorem with the plastic potential |t_t| of a non-dilating wall;
        Drucker 1954 for Coulomb friction). And every lambda(F) solved."""
        F, history = self.factor_of_safety(self.mu, log=log)
        if self.walls != "coulomb" or self.associated_slip:
            return F, F, history
        F_lower, lower = self.factor_of_safety(0.0, log=log)
        return F, F_lower, history + lower


def run_hopper(hopper, case, out, extra):
    """One `hopper run` of a case with max_rounds = 1 and no pictures; the
    search's bracket and the run's seconds. extra: TOML after the [opening]
    header (bare keys there are [opening] keys, then any tables)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    toml = out.parent / (out.name + ".toml")
    toml.write_text(f'base = "{case.resolve()}"\n[opening]\nmax_rounds = 1\n{extra}'
                    "[output]\nplots = false\n")
    start = time.time()
    p = subprocess.run([str(hopper), "run", str(toml), "--out", str(out)],
                       env=dict(os.environ, OMP_NUM_THREADS="1"), capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"hopper run {toml} failed: {p.stderr.strip()[-500:]}")
    s = json.loads((out / "summary.json").read_text())
    collapse = s["opening"]["collapse"]
    # The Newton search's own bracket, not F as the static limit may have overruled it.
    return (collapse.get("search_bracket", collapse["bracket"]), time.time() - start,
            collapse.get("static_limit", {}))


# The walls a comparison can have, and the TOML that sets them in the run.
# The cone program is the FE's own problem for all but "coulomb", the
# physical wall that slips without dilating, whose limit it brackets.
WALLS = {"fixed": '[walls]\ncondition = "fixed"\n',
         "slip": '[walls]\ncondition = "slip"\n',
         "coulomb": '[walls]\ncondition = "coulomb"\n',
         "associated": '[walls]\ncondition = "coulomb"\nflow_rule = "associated"\n'}


def compare(hopper, case, runs, name, extra, walls, reuse=False):
    """The search's F against the static limit on one case and wall condition
    (a key of WALLS; with reuse: the row kept from an earlier call, if there
    is one)."""
    out = runs / name
    kept = out / "static_limit_row.json"
    if reuse and kept.is_file():
        row = json.loads(kept.read_text())
        if row.get("lower_end") == LOWER_END:
            return row
    bracket, fe_seconds, driver = run_hopper(hopper, case, out, extra + WALLS[walls])
    problem = StaticLimit(out)
    print(f"{name}: {problem.describe()}", flush=True)
    start = time.time()
    F, F_lower, history = problem.limit(log=lambda m: print(m, flush=True))
    row = {"case": name, "walls": walls, "dofs": 2 * len(problem.h.nodes),
           "search_F_lo": bracket[0], "search_F_hi": bracket[1], "static_F": round(F, 4),
           "static_F_lower": round(F_lower, 4), "lower_end": LOWER_END,
           "below_static_percent": round(100 * (1 - bracket[0] / F), 2),
           # (the non-dilating wall: the search inside its bracket)
           "inside_bracket": (bool(F_lower * (1 - LOWER_BOUND_SLACK) <= bracket[0]
                                   <= F * (1 + LOWER_BOUND_SLACK))
                              if walls == "coulomb" else ""),
           "search_s": round(fe_seconds, 1), "static_s": round(time.time() - start, 1),
           "cone_programs": len(history),
           # The driver's own static limit (src/plasticity/static_limit.h, C++,
           # its own interior point on the FE's forms): the same program, so the
           # same F (not computed for the bilateral slip wall).
           "driver_static_F": round(driver["factor_of_safety"], 4)
           if driver.get("computed") else "",
           "driver_static_F_lower": round(driver["factor_of_safety_lower"], 4)
           if driver.get("factor_of_safety_lower") is not None else "",
           "driver_static_s": round(driver.get("seconds", math.nan), 2)
           if driver.get("computed") else ""}
    print(row, flush=True)
    kept.write_text(json.dumps(row))
    return row


# What a kept row's lower end is (rows of an older bench, with another, are
# computed again by --reuse).
LOWER_END = "frictionless wall"


# The checks of --check: the shallow bin of the chart test, uniform cohesion,
# coarse mesh (a cone program takes about a second), the four walls.
CHECK_CASE = ROOT / "tests" / "cases" / "chart_shallow.toml"
# ... and what they allow: on the problems the cone program shares with the
# FE, the search's F_lo is a lower bound of the discrete limit (up to the
# cone program's tolerance, the slack) and short of it by at most
# MAX_SHORTFALL; the non-dilating wall's F_lo lies inside its bracket (to
# the slack at either end).
LOWER_BOUND_SLACK = 1e-3
MAX_SHORTFALL = 0.03
# ... and this script's F and the driver's, each a secant to |lambda - 1| <
# 1e-4 (F to ~3e-5), rounded to 4 digits:
SAME_PROGRAM_TOLERANCE = 5e-4

M1 = "[mesh]\nsize_bulk = 0.04\nsize_outlet = 0.01\nsize_transition = 0.01\n"
FILLING = 'consolidation = "filling"\n'
BENCH = [("M1 40/10 mm, fixed walls", M1, "fixed"),
         ("M1 40/10 mm, frictionless walls", M1, "slip"),
         ("M1 40/10 mm, Coulomb walls, associated slip", M1, "associated"),
         ("M1 40/10 mm, Coulomb walls (the case's)", M1, "coulomb"),
         ("M1 40/10 mm, fixed walls, filling consolidation", FILLING + M1, "fixed"),
         ("M1 40/10 mm, frictionless walls, filling consolidation", FILLING + M1, "slip"),
         ("M1 40/10 mm, Coulomb walls, associated slip, filling consolidation", FILLING + M1,
          "associated"),
         ("M1 40/10 mm, Coulomb walls, filling consolidation (the source's)", FILLING + M1,
          "coulomb")]


def check(hopper, runs):
    failures = []
    for walls in ["fixed", "slip", "associated", "coulomb"]:
        r = compare(hopper, CHECK_CASE, runs, f"shallow_{walls}", "", walls)
        if r["search_F_lo"] > r["static_F"] * (1 + LOWER_BOUND_SLACK):
            failures.append(f"{walls}: the search's equilibrium at F = {r['search_F_lo']} is above "
                            f"the static limit {r['static_F']}: no admissible stress carries it")
        if walls == "coulomb":
            # The non-dilating wall's limit is only bracketed: the search must
            # land inside (the row's own test, as the bench reports it).
            if not r["inside_bracket"]:
                failures.append(f"coulomb: the search's F_lo {r['search_F_lo']} is outside the "
                                f"bracket [{r['static_F_lower']}, {r['static_F']}] of the "
                                "non-dilating wall's limit")
        elif r["below_static_percent"] > 100 * MAX_SHORTFALL:
            failures.append(f"{walls}: the search stops {r['below_static_percent']} % short of "
                            f"the static limit {r['static_F']} (allowed {100 * MAX_SHORTFALL} %)")
        # Two implementations of one program: this script's (CVXOPT) and the
        # driver's (C++). The bilateral slip wall is this script's alone.
        pairs = [("static_F", "driver_static_F")]
        if walls == "coulomb":
            pairs.append(("static_F_lower", "driver_static_F_lower"))
        for mine, theirs in pairs:
            if walls == "slip":
                continue
            if r[theirs] == "" or abs(r[theirs] - r[mine]) > SAME_PROGRAM_TOLERANCE * r[mine]:
                failures.append(f"{walls}: the driver's static limit {r[theirs]!r} is not this "
                                f"script's {r[mine]} (to {SAME_PROGRAM_TOLERANCE})")
    for f in failures:
        print("FAIL", f)
    return 1 if failures else 0


# The critical outlet width of the shallow bin (uniform c = 250 Pa, coarse mesh)
# both ways: F(B) of the search and of the static limit, B_crit where F = 1.
OUTLETS = [0.08, 0.12, 0.16, 0.20, 0.25]


def critical_width(widths, F):
    """B where F(B) = 1, linear between the two widths that bracket it."""
    for (b0, f0), (b1, f1) in zip(zip(widths, F), zip(widths[1:], F[1:])):
        if (f0 - 1) * (f1 - 1) <= 0 and f0 != f1:
            return b0 + (1 - f0) * (b1 - b0) / (f1 - f0)
    return math.nan


def markdown_rows(rows, first):
    def limit(r):
        if r["walls"] != "coulomb":
            return f"{r['static_F']:.4f}"
        return f"[{r['static_F_lower']:.4f}, {r['static_F']:.4f}]"

    def versus(r):
        if r["walls"] != "coulomb":
            return f"short by {r['below_static_percent']:.1f} %"
        return (f"{'inside' if r['inside_bracket'] else 'OUTSIDE'}, "
                f"{r['below_static_percent']:.1f} % below its top")

    return [f"| {r[first]} | {r['dofs']} | [{r['search_F_lo']:.4f}, {r['search_F_hi']:.4f}] | "
            f"{limit(r)} | {versus(r)} | {r['search_s']} | "
            f"{r['static_s']} ({r['cone_programs']}) |" for r in rows]


WIDTH_WALLS = {"slip": "frictionless", "associated": "Coulomb, associated slip",
               "coulomb": "Coulomb (slipping without dilating)"}


def bench(hopper, runs, reuse):
    slug = lambda name: re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
    rows = []
    for name, extra, walls in BENCH:
        r = compare(hopper, ROOT / "cases" / "case1_collapse.toml", runs, slug(name), extra,
                    walls, reuse)
        rows.append(dict(r, case=name))
    widths = []
    for walls in WIDTH_WALLS:
        for B in OUTLETS:
            r = compare(hopper, CHECK_CASE, runs, f"shallow_{walls}_B{B}",
                        f"[geometry]\noutlet_width = {B}\n", walls, reuse)
            widths.append(dict(r, case=f"shallow bin, {walls} walls", outlet_m=B))
    table = [dict(r, outlet_m="") for r in rows] + widths
    fields = list(dict.fromkeys(k for r in table for k in r))
    with open(RESULTS / "static_limit.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, restval="")
        w.writeheader()
        w.writerows(table)
    head = ["| {} | dofs | search's bracket | static limit F | search against it | "
            "search s | static s (cone programs) |", "|---|---|---|---|---|---|---|"]
    lines = ["# The search's F against the discrete static limit "
             "(`/usr/bin/python3 bench/static_limit.py --bench`)",
             "",
             "The static limit is the largest F at which the same discrete problem (P2, the "
             "three-point rule, the run's density and cohesion) has a statically admissible "
             "stress field: the cone program of bench/static_limit.py, solved without load "
             "steps or Newton. With fixed and frictionless walls, and with Coulomb walls whose "
             "slip follows the associated rule (`[walls] flow_rule = \"associated\"`), the "
             "two are the same problem, so the search's F can only be below it, and the "
             "shortfall is Newton's. The physical Coulomb wall slips without dilating: its "
             "limit has no static theorem, only a bracket (Radenkovic's theorems, Drucker "
             "1954), between the cone program with the wall's adhesion alone (frictionless "
             "here, below) and the one with its friction (above), and the search must land "
             "inside it (docs/numerics.md, \"An independent F\"). Search: the first round, "
             "sharp surface, Newton's cap 150, one core; each run compared on its own cells.",
             "",
             "## Case 1, 40/10 mm (flow consolidation unless said)",
             "",
             head[0].format("case"), head[1]] + markdown_rows(rows, "case")
    lines += ["", "## The critical outlet width: shallow bin, uniform c = 250 Pa, coarse mesh "
              "(tests/cases/chart_shallow.toml)", ""]
    for walls, title in WIDTH_WALLS.items():
        part = [r for r in widths if r["case"].endswith(f" {walls} walls")]
        lines += [f"### {title} walls", "",
                  head[0].format("outlet (m)"), head[1]] + markdown_rows(part, "outlet_m")
        b_search = critical_width(OUTLETS, [r["search_F_lo"] for r in part])
        b_static = critical_width(OUTLETS, [r["static_F"] for r in part])
        line = (f"Critical width (F = 1, linear between outlets): search {b_search:.4f} m, "
                f"static limit {b_static:.4f} m ({100 * (b_search / b_static - 1):+.1f} %)")
        if walls == "coulomb":
            b_lower = critical_width(OUTLETS, [r["static_F_lower"] for r in part])
            line = (f"Critical width (F = 1, linear between outlets): search {b_search:.4f} m, "
                    f"against [{b_lower:.4f}, {b_static:.4f}] m from the static limits "
                    "(the frictionless wall's, the friction's)")
        lines += ["", line + ".", ""]
    (RESULTS / "static_limit.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, nargs="?", help="a results directory to analyse")
    ap.add_argument("--walls", choices=["fixed", "slip", "coulomb"],
                    help="the wall condition (default: the run's)")
    ap.add_argument("--json", type=Path, help="write F and every cone program here")
    ap.add_argument("--check", action="store_true",
                    help="the shallow-bin checks (a test): exit 1 if one fails")
    ap.add_argument("--bench", action="store_true",
                    help="case 1 on M1 (four walls, both consolidations) and the shallow bin's critical outlet "
                         "width: bench/results/static_limit.{md,csv}")
    ap.add_argument("--hopper", type=Path, default=ROOT / "build" / "hopper")
    ap.add_argument("--runs", type=Path, default=ROOT / "bench" / "runs" / "static_limit")
    ap.add_argument("--reuse", action="store_true",
                    help="--bench: keep the rows of runs already in --runs")
    a = ap.parse_args()
    if a.check:
        sys.exit(check(a.hopper, a.runs))
    if a.bench:
        bench(a.hopper, a.runs, a.reuse)
        return
    if a.run is None:
        ap.error("give a results directory, --check or --bench")
    problem = StaticLimit(a.run, a.walls)
    print(f"{a.run}: {problem.describe()}", flush=True)
    if a.walls and a.walls != problem.summary["walls"]:
        print(f"note: the run was filled with {problem.summary['walls']} walls; its cells' "
              "density and cohesion follow from that filling, so this F is not comparable "
              "with the run's own search", flush=True)
    start = time.time()
    try:
        F, F_lower, history = problem.limit(log=lambda m: print(m, flush=True))
    except RuntimeError as e:
        sys.exit(f"static_limit.py: {a.run}: {e}")
    seconds = time.time() - start
    bracket = problem.summary.get("opening", {}).get("collapse", {}).get("bracket")
    limit = f"F = {F:.4f}" if F_lower == F else f"F in [{F_lower:.4f}, {F:.4f}]"
    print(f"static limit: {limit} ({len(history)} cone programs, {seconds:.1f} s); "
          f"the search's bracket {bracket}")
    if a.json:
        a.json.write_text(json.dumps({"run": str(a.run), "walls": problem.walls, "F": F,
                                      "F_lower": F_lower,
                                      "weight": problem.weight, "seconds": seconds,
                                      "cone_programs": history, "search_bracket": bracket},
                                     indent=1))


if __name__ == "__main__":
    main()
