#!/usr/bin/env python3
"""kle3's ABA and ABA Jacobians vs Pinocchio called from Python, same URDFs, one run.

Pinocchio: pin.aba and pin.computeABADerivatives (binding overhead included, as a Python user
sees it). kle3: robots/examples/dynamics_timing (release build). Prints medians and ratios.

Usage: python3 tools/bench/aba_vs_pinocchio.py   (uses tools/oracles/.venv)
"""
import json
import os
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tools", "oracles"))
import _venv  # noqa: E402

_venv.ensure("requirements-rbd.txt")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

ROBOTS = [("half_cheetah", "robots/urdf/half_cheetah.urdf", None),
          ("panda", "robots/tests/fixtures/urdf/panda.urdf", None)]


def median_us(f, reps=2000, inner=20):
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(inner):
            f()
        ts.append((time.perf_counter() - t) * 1e6 / inner)
    ts.sort()
    return ts[len(ts) // 2]


def main():
    for name, urdf, cfg in ROBOTS:
        model = pin.buildModelFromUrdf(os.path.join(ROOT, urdf))
        data = model.createData()
        q = pin.neutral(model)
        v = np.array([0.5 * np.cos(i) for i in range(model.nv)])
        tau = np.array([0.1 * i for i in range(model.nv)])
        t_aba = median_us(lambda: pin.aba(model, data, q, v, tau))
        t_der = median_us(lambda: pin.computeABADerivatives(model, data, q, v, tau), reps=500)
        args = ["cargo", "run", "-q", "--release", "-p", "kle3-robots", "--example", "dynamics_timing", "--",
                os.path.join(ROOT, urdf)] + ([os.path.join(ROOT, cfg)] if cfg else [])
        r = json.loads(subprocess.run(args, cwd=ROOT, check=True, capture_output=True, text=True).stdout)
        print(f"{name} ({model.nv} dof): ABA kle3 {r['aba_us']:.2f} µs vs Pinocchio {t_aba:.2f} µs "
              f"(ratio {r['aba_us'] / t_aba:.2f}); Jacobians kle3 {r['aba_jacobians_us']:.2f} µs vs "
              f"Pinocchio computeABADerivatives {t_der:.2f} µs (ratio {r['aba_jacobians_us'] / t_der:.2f})")


if __name__ == "__main__":
    main()
