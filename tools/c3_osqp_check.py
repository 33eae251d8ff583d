#!/usr/bin/env python3
"""Solve one tray C3+ instance independently, with OSQP as the reference does, and compare.

Dev tooling, not used at run time. Input: the JSON of
    ctl inspect tray-plan GAINS --x0 .. --target .. --problem
(from a file argument or stdin). This script re-implements, from c3.md and nothing else, the
C3+ solve of that instance:
  - scale_lcs (c3.md 1.9): s = |A|_F / |D|_F, D <- sD, E, H, c <- /s (computed here, and compared
    with the s ctl used);
  - the QP step (c3.md 2.2, 3.2) as one sparse QP over x_0..x_N, lambda, u, eta, solved by
    OSQP; the consensus term only on the lambda and eta blocks, input cost u^T R u (first solve);
  - the closed-form C3+ projection (c3.md 3.2), the dual update and the rho schedule (2.4);
  - the final QP with target delta.
It prints the largest differences to ctl's plan (final-QP x, u, lambda and the plan's u) and
exits with status 1 when one exceeds --tol.

OSQP settings: --settings reference (DAIRLab/c3 core/configs/solver_options_default.yaml,
c3.md 2.2), dairlib (dairlib examples/franka/parameters/franka_c3_qp_settings.yaml) or precise
(tight tolerances, the default: the check is then of the algorithm, not of OSQP's accuracy).

Requires numpy, scipy and osqp (pip install osqp).
"""
import argparse
import json
import sys

import numpy as np
import osqp
import scipy.sparse as sp

SETTINGS = {
    "reference": dict(max_iter=1000, rho=1e-4, sigma=1e-6, eps_abs=1e-5, eps_rel=1e-5,
                      eps_prim_inf=1e-5, eps_dual_inf=1e-5, alpha=1.6, polishing=True,
                      polish_refine_iter=3, scaling=10, adaptive_rho=True,
                      adaptive_rho_interval=0, adaptive_rho_tolerance=5,
                      adaptive_rho_fraction=0.4, check_termination=25, warm_starting=True,
                      scaled_termination=True),
    "dairlib": dict(max_iter=1000, rho=0.1, sigma=1e-6, eps_abs=1e-5, eps_rel=1e-5,
                    eps_prim_inf=1e-5, eps_dual_inf=1e-5, alpha=1.6, polishing=True,
                    polish_refine_iter=1, scaling=1, adaptive_rho=True, adaptive_rho_interval=0,
                    adaptive_rho_tolerance=5, adaptive_rho_fraction=0.4, check_termination=100,
                    warm_starting=True, scaled_termination=True),
    "precise": dict(max_iter=200000, eps_abs=1e-10, eps_rel=1e-10, eps_prim_inf=1e-12,
                    eps_dual_inf=1e-12, polishing=True, polish_refine_iter=10),
}


def solve(p, settings):
    A, B, D, E, F, H = (np.array(p[k], dtype=float) for k in "ABDEFH")
    d, c = np.array(p["d"], dtype=float), np.array(p["c"], dtype=float)
    n, k = B.shape
    m = D.shape[1]
    N = p["horizon"]
    s = np.linalg.norm(A) / np.linalg.norm(D) if p["scale_lcs"] else 1.0
    D, E, H, c = D * s, E / s, H / s, c / s
    Q, R = np.diag(p["q"]), np.diag(p["r"])
    g, U = np.array(p["g"]), np.array(p["u"])
    if len(g) != n + 2 * m + k:
        raise SystemExit("only the C3+ projection (z = [x, lambda, u, eta]) is implemented here")
    g_l, g_e = g[n:n + m], g[n + m + k:]
    u_l, u_e = U[n:n + m], U[n + m + k:]
    x0, xd = np.array(p["x0"]), np.array(p["x_des"])

    def vec(b, fill):
        return None if b is None else np.array([fill if v is None else v for v in b], float)

    umin, umax = vec(p["u_min"], -np.inf), vec(p["u_max"], np.inf)
    xmin, xmax = vec(p["x_min"], -np.inf), vec(p["x_max"], np.inf)

    nx = (N + 1) * n
    per = 2 * m + k
    nv = nx + N * per
    X = lambda i: slice(i * n, (i + 1) * n)
    L = lambda i: slice(nx + i * per, nx + i * per + m)
    Uu = lambda i: slice(nx + i * per + m, nx + i * per + m + k)
    Et = lambda i: slice(nx + i * per + m + k, nx + (i + 1) * per)
    rows, lo, hi = [], [], []

    def add(blocks, l, h):
        r = sp.lil_matrix((len(l), nv))
        for sl, M in blocks:
            r[:, sl] = M
        rows.append(r.tocsr())
        lo.extend(l)
        hi.extend(h)

    add([(X(0), np.eye(n))], x0, x0)
    for i in range(N):
        add([(X(i + 1), -np.eye(n)), (X(i), A), (Uu(i), B), (L(i), D)], -d, -d)
        add([(Et(i), -np.eye(m)), (X(i), E), (L(i), F), (Uu(i), H)], -c, -c)
        if umin is not None or umax is not None:
            lo_u = umin if umin is not None else np.full(k, -np.inf)
            hi_u = umax if umax is not None else np.full(k, np.inf)
            add([(Uu(i), np.eye(k))], lo_u, hi_u)
    if xmin is not None or xmax is not None:
        lo_x = xmin if xmin is not None else np.full(n, -np.inf)
        hi_x = xmax if xmax is not None else np.full(n, np.inf)
        sel = np.isfinite(lo_x) | np.isfinite(hi_x)
        for i in range(1, N):  # knots 1..N-1 only (c3.md 2.2)
            add([(X(i), np.eye(n)[sel])], lo_x[sel], hi_x[sel])
    Acon = sp.vstack(rows).tocsc()
    lo = np.where(np.isfinite(lo), lo, -1e30)
    hi = np.where(np.isfinite(hi), hi, 1e30)

    def qp(scale, t_l, t_e, warm):
        P = sp.lil_matrix((nv, nv))
        q = np.zeros(nv)
        for i in range(N + 1):
            P[X(i), X(i)] = 2 * Q
            q[X(i)] = -2 * Q @ xd
        for i in range(N):
            P[Uu(i), Uu(i)] = 2 * R
            P[L(i), L(i)] = np.diag(2 * scale * g_l)
            q[L(i)] = -2 * scale * g_l * t_l[i]
            P[Et(i), Et(i)] = np.diag(2 * scale * g_e)
            q[Et(i)] = -2 * scale * g_e * t_e[i]
        solver = osqp.OSQP()
        solver.setup(sp.triu(P.tocsc()).tocsc(), q, Acon, lo, hi, verbose=False, **settings)
        if warm is not None:
            solver.warm_start(x=warm)
        r = solver.solve()
        if r.x is None or not np.all(np.isfinite(r.x)):
            raise SystemExit(f"OSQP failed: {r.info.status}")
        return r.x, r.info.status

    dl = [np.zeros(m) for _ in range(N)]
    # delta's gap copies start at 0 (the reference) or, with delta_gap_init, at max(0, E x0 + c).
    de0 = np.maximum(E @ x0 + c, 0.0) if p.get("delta_gap_init") else np.zeros(m)
    de = [de0.copy() for _ in range(N)]
    wl = [np.zeros(m) for _ in range(N)]
    we = [np.zeros(m) for _ in range(N)]
    scale, y, statuses = 1.0, None, []
    u_delta = None
    for _ in range(p["admm_iterations"]):
        y, st = qp(scale, [dl[i] - wl[i] for i in range(N)], [de[i] - we[i] for i in range(N)], y)
        statuses.append(st)
        u_delta = [y[Uu(i)].copy() for i in range(N)]
        for i in range(N):
            lc, ec = y[L(i)] + wl[i], y[Et(i)] + we[i]
            zero_l = np.sqrt(u_e) * ec > np.sqrt(u_l) * lc
            dl[i] = np.where(zero_l, 0.0, np.maximum(lc, 0.0))
            de[i] = np.where(zero_l, np.maximum(ec, 0.0), 0.0)
            wl[i] = (wl[i] + y[L(i)] - dl[i]) / p["rho_scale"]
            we[i] = (we[i] + y[Et(i)] - de[i]) / p["rho_scale"]
        scale *= p["rho_scale"]
    y, st = qp(scale, dl, de, y)
    statuses.append(st)
    return dict(
        s=s,
        x=[y[X(i)] for i in range(N + 1)],
        lam=[y[L(i)] * s for i in range(N)],
        u=[y[Uu(i)] for i in range(N)],
        u_plan=u_delta if not p["end_on_qp_step"] else [y[Uu(i)] for i in range(N)],
        statuses=statuses,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file", nargs="?", help="JSON of ctl inspect tray-plan --problem (default stdin)")
    ap.add_argument("--settings", choices=sorted(SETTINGS), default="precise")
    ap.add_argument("--tol", type=float, default=1e-6, help="largest allowed difference")
    a = ap.parse_args()
    out = json.load(open(a.file) if a.file else sys.stdin)
    if "problem" not in out:
        raise SystemExit("no `problem` in the input: run ctl inspect tray-plan with --problem")
    if out["projection"] != "c3plus":
        raise SystemExit(f"projection {out['projection']}: only c3plus is implemented here")
    r = solve(out["problem"], SETTINGS[a.settings])
    knots = out["knots"]
    diff = {
        "scale": abs(r["s"] - out["problem"]["scale"]),
        "x_qp": max(np.abs(r["x"][i] - np.array(kn["x_qp"])).max() for i, kn in enumerate(knots)),
        "u_qp": max(np.abs(r["u"][i] - np.array(kn["u_qp"])).max() for i, kn in enumerate(knots)),
        "lambda_qp": max(np.abs(r["lam"][i] - np.array(kn["lambda_qp"])).max()
                         for i, kn in enumerate(knots)),
        "u_plan": max(np.abs(r["u_plan"][i] - np.array(kn["u"])).max() for i, kn in enumerate(knots)),
        "x_final": np.abs(r["x"][-1] - np.array(out["x_final"])).max(),
    }
    worst = max(diff.values())
    print(json.dumps({"settings": a.settings, "osqp_status": r["statuses"],
                      "max_abs_difference": diff, "tol": a.tol, "ok": bool(worst <= a.tol)}))
    sys.exit(0 if worst <= a.tol else 1)


if __name__ == "__main__":
    main()
