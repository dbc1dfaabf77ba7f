#!/usr/bin/env python3
"""GP oracle: writes core/tests/fixtures/gp_oracle.json.

scikit-learn's GaussianProcessRegressor with a fixed kernel s²·RBF(ℓ) (ConstantKernel × RBF,
bounds "fixed", optimizer=None) and alpha = σ² (noise on the diagonal), normalize_y=False.
For each case: training data, test inputs, predicted means and standard deviations, and the log
marginal likelihood with its gradient with respect to (ln s², ln ℓ...) from a free copy of the
kernel. The Rust tests compare kle3's SparseGp (budget ≥ data size) to 1e-8.

Usage: python3 tools/oracles/gp_oracle.py   (creates tools/oracles/.venv on first use)
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _venv  # noqa: E402

_venv.ensure("requirements-gp.txt")

import numpy as np  # noqa: E402
import sklearn  # noqa: E402
from sklearn.gaussian_process import GaussianProcessRegressor  # noqa: E402
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel  # noqa: E402

OUT = os.path.join(_venv.HERE, "..", "..", "core", "tests", "fixtures", "gp_oracle.json")
SEED = 20261214


def case(rng, name, n, d, p, lengthscales, signal, noise, n_test):
    x = rng.uniform(-1.5, 1.5, size=(n, d))
    w = rng.standard_normal((d, p))
    y = np.sin(2.0 * x @ w) + 0.3 * (x ** 2) @ np.ones((d, p)) + 0.05 * rng.standard_normal((n, p))
    xt = rng.uniform(-2.0, 2.0, size=(n_test, d))
    fixed = ConstantKernel(signal, constant_value_bounds="fixed") * RBF(
        length_scale=lengthscales, length_scale_bounds="fixed")
    gpr = GaussianProcessRegressor(kernel=fixed, alpha=noise, optimizer=None, normalize_y=False)
    gpr.fit(x, y if p > 1 else y[:, 0])
    mean, std = gpr.predict(xt, return_std=True)
    mean = mean.reshape(n_test, p)
    std = std.reshape(n_test, -1)[:, 0]  # the same for every output
    free = ConstantKernel(signal) * RBF(length_scale=lengthscales)
    gfree = GaussianProcessRegressor(kernel=free, alpha=noise, optimizer=None, normalize_y=False)
    gfree.fit(x, y if p > 1 else y[:, 0])
    lml, grad = gfree.log_marginal_likelihood(gfree.kernel_.theta, eval_gradient=True)
    return {
        "name": name, "lengthscales": list(map(float, lengthscales)), "signal_variance": signal,
        "noise_variance": noise, "x": x.tolist(), "y": y.tolist(), "x_test": xt.tolist(),
        "mean": mean.tolist(), "std": std.tolist(),
        "log_marginal_likelihood": float(lml),
        # sklearn's θ order: (ln s², ln ℓ_1..ln ℓ_D)
        "lml_gradient_sklearn_order": grad.tolist(),
    }


def fit_case(rng):
    """Maximum-likelihood hyperparameters: C(s²)·RBF(ℓ) + White(σ²), L-BFGS-B from a fixed start."""
    x = rng.uniform(-3.0, 3.0, size=(60, 1))
    y = np.sin(2.0 * x[:, 0]) + 0.01 * rng.uniform(-1.0, 1.0, size=60)
    kernel = ConstantKernel(0.2, (1e-5, 1e5)) * RBF(3.0, (1e-5, 1e5)) + WhiteKernel(0.1, (1e-9, 1e3))
    gpr = GaussianProcessRegressor(kernel=kernel, alpha=0.0, n_restarts_optimizer=0, normalize_y=False)
    gpr.fit(x, y)
    k = gpr.kernel_
    return {
        "x": x.tolist(), "y": y[:, None].tolist(),
        "start": {"lengthscale": 3.0, "signal_variance": 0.2, "noise_variance": 0.1},
        "fitted": {"lengthscale": float(k.k1.k2.length_scale), "signal_variance": float(k.k1.k1.constant_value),
                   "noise_variance": float(k.k2.noise_level)},
        "log_marginal_likelihood": float(gpr.log_marginal_likelihood_value_),
    }


def main():
    rng = np.random.default_rng(SEED)
    cases = [
        case(rng, "1d-1out", 30, 1, 1, [0.5], 1.3, 1e-2, 25),
        case(rng, "3d-ard-2out", 60, 3, 2, [0.3, 0.8, 1.5], 0.7, 1e-3, 25),
        case(rng, "10d-1out", 80, 10, 1, [1.2] * 10, 2.0, 1e-4, 20),
    ]
    meta = {"generator": "tools/oracles/gp_oracle.py", "seed": SEED,
            "numpy": np.__version__, "scikit-learn": sklearn.__version__}
    fit = fit_case(rng)
    with open(OUT, "w") as f:
        json.dump({"meta": meta, "cases": cases, "fit": fit}, f)
    print(f"wrote {len(cases)} cases to {os.path.relpath(OUT)}")


if __name__ == "__main__":
    main()
