#!/usr/bin/env python3
"""LQR oracle: writes core/tests/fixtures/lqr_oracle.json.

Random stabilisable systems with n in {4, 6, 12, 22} and m in {1, 2, 3, 4}, continuous and
discrete, solved by scipy (solve_continuous_are / solve_discrete_are) and cross-checked with
python-control (lqr / dlqr). Draws whose P has condition number > 1e8 are redrawn (the count is
recorded per case): there no solver can be compared at 1e-8. The Rust tests compare kle3's K and P with these to 1e-8 relative.

Usage: python3 tools/oracles/lqr_oracle.py   (creates tools/oracles/.venv on first use)
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _venv  # noqa: E402

_venv.ensure("requirements-lqr.txt")

import control  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.linalg import solve_continuous_are, solve_discrete_are  # noqa: E402

OUT = os.path.join(_venv.HERE, "..", "..", "core", "tests", "fixtures", "lqr_oracle.json")
SEED = 20261213


def rel(a, b):
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def problem(rng, n, m, discrete):
    a = rng.standard_normal((n, n)) * (1.5 / np.sqrt(n))
    if discrete:
        a *= 1.15 / max(abs(np.linalg.eigvals(a)))  # some modes outside the unit circle
    b = rng.standard_normal((n, m))
    # Q: full rank half of the time, rank n/2 (still detectable generically) otherwise.
    p = n if rng.random() < 0.5 else max(1, n // 2)
    c = rng.standard_normal((p, n))
    q = c.T @ c
    lr = rng.standard_normal((m, m))
    r = lr @ lr.T + 0.5 * np.eye(m)
    return a, b, q, r


def main():
    rng = np.random.default_rng(SEED)
    cases = []
    for discrete in (False, True):
        for n in (4, 6, 12, 22):
            for m in (1, 2, 3, 4):
                # A 1e-8 comparison is only meaningful where P is determined to 1e-8 by the data:
                # redraw the (rare, single-input n = 22) problems whose P has cond > 1e8.
                redraws = 0
                while True:
                    a, b, q, r = problem(rng, n, m, discrete)
                    solve = solve_discrete_are if discrete else solve_continuous_are
                    if np.linalg.cond(solve(a, b, q, r)) <= 1e8:
                        break
                    redraws += 1
                if discrete:
                    p = solve_discrete_are(a, b, q, r)
                    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
                    kc, pc, _ = control.dlqr(a, b, q, r)
                    cl = max(abs(np.linalg.eigvals(a - b @ k)))
                    assert cl < 1
                else:
                    p = solve_continuous_are(a, b, q, r)
                    k = np.linalg.solve(r, b.T @ p)
                    kc, pc, _ = control.lqr(a, b, q, r)
                    cl = max(np.linalg.eigvals(a - b @ k).real)
                    assert cl < 0
                # The two oracles must agree far below the tolerance the Rust tests use.
                assert rel(np.asarray(kc), k) < 1e-9 and rel(np.asarray(pc), p) < 1e-9, (n, m, discrete)
                cases.append({
                    "kind": "discrete" if discrete else "continuous",
                    "n": n, "m": m,
                    "a": a.tolist(), "b": b.tolist(), "q": q.tolist(), "r": r.tolist(),
                    "p": p.tolist(), "k": k.tolist(),
                    "scipy_vs_control_k": rel(np.asarray(kc), k),
                    "cond_p": float(np.linalg.cond(p)),
                    "redraws": redraws,
                })
    meta = {
        "generator": "tools/oracles/lqr_oracle.py",
        "seed": SEED,
        "numpy": np.__version__, "scipy": scipy.__version__, "control": control.__version__,
    }
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump({"meta": meta, "cases": cases}, f)
    print(f"wrote {len(cases)} cases to {os.path.relpath(OUT)}")


if __name__ == "__main__":
    main()
