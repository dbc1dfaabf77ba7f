#!/usr/bin/env python3
"""kle3's linear-independence importance vs scikit-learn's predict(return_std=True), same data, one run.

M = 80 stored points with 10-D inputs and 3 outputs, N = 100 samples, RBF(ℓ = 1.5), s² = 1, σ² = 1e-3.
scikit-learn's latent std² is exactly kle3's δ (checked to 1e-9 here). Prints medians and the ratio.

Usage: python3 tools/bench/gp_importance_vs_sklearn.py   (uses tools/oracles/.venv; builds the example)
"""
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tools", "oracles"))
import _venv  # noqa: E402

_venv.ensure("requirements-gp.txt")

import numpy as np  # noqa: E402
from sklearn.gaussian_process import GaussianProcessRegressor  # noqa: E402
from sklearn.gaussian_process.kernels import RBF, ConstantKernel  # noqa: E402


def main():
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, size=(80, 10))
    y = np.sin(x[:, :3])
    s = rng.uniform(-1, 1, size=(100, 10))
    kernel = ConstantKernel(1.0, "fixed") * RBF(1.5, "fixed")
    gpr = GaussianProcessRegressor(kernel=kernel, alpha=1e-3, optimizer=None).fit(x, y)
    times = []
    for _ in range(300):
        t = time.perf_counter()
        _, std = gpr.predict(s, return_std=True)
        times.append((time.perf_counter() - t) * 1e6)
    times.sort()
    sk = times[len(times) // 2]
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump({"x": x.tolist(), "y": y.tolist(), "samples": s.tolist(), "lengthscale": 1.5,
                   "signal_variance": 1.0, "noise_variance": 1e-3}, f)
        path = f.name
    out = subprocess.run(["cargo", "run", "-q", "--release", "-p", "kle3-core", "--example",
                          "gp_importance_timing", "--", path], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    os.unlink(path)
    r = json.loads(out)
    var = std.reshape(100, -1)[:, 0] ** 2
    err = float(np.max(np.abs(np.array(r["delta"]) - var)))
    assert err < 1e-9, f"kle3 δ and scikit-learn std² differ by {err}"
    print(f"scikit-learn predict(return_std=True): median {sk:.1f} µs")
    print(f"kle3 LinearIndependence (N=100, M=80): median {r['median_us']:.1f} µs, p90 {r['p90_us']:.1f} µs")
    print(f"ratio scikit-learn / kle3: {sk / r['median_us']:.1f}x   (max |δ − std²| = {err:.1e})")


if __name__ == "__main__":
    main()
