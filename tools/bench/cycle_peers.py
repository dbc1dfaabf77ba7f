"""The planning cycle of a linear-model kle3 experiment in NumPy and in jitted JAX, checked
against kle3's own numbers for the same cycle, then timed.

Input: the JSON that `kle3 bench CONFIG --export FILE` writes (the model's exact step
x⁺ = Φ_x x + Φ_u u + φ₀, μ(x) = clamp(c − Kx), V(x) = (x − x_c)ᵀP(x − x_c), the cycle's samples,
p, memory, settings, and kle3's results). Both peers implement the same cycle as kle3
(docs/design.md, steps 3–8; core/src/explore/controller/plan.rs):

  1. nominal rollout under μ over H steps; J(0) = w_KL·D_KL(p ‖ q) over the predicted points
     v_1..v_H and the remembered ones (kernels e^{−½‖s̃_j − ṽ_k‖²}, whitened);
  2. the adjoint ρ_k = dJ/dx_k (NumPy: the backward recursion; JAX: jax.grad through the rollout)
     and g_k = h_uᵀρ_{k+1};
  3. δμ⋆_k = clamp(−g_k/R, u_min − μ_k, u_max − μ_k), MIG_k = g_k·δ_k, τ = argmin MIG; at τ the
     Lyapunov-rate cap c·δ ≤ β_max (c = h_uᵀ∇V(x_τ)) by its multiplier (bisection);
  4. the λ line search: the candidates λ₀ωⁱ (distinct whole steps), each a rollout holding
     sat(μ(x_τ) + δ) over the window, refused on leaving a state limit or exceeding β_max, the
     first with J(λ) < J(0) (armijo = 0) accepted. NumPy: in turn until one is accepted, as
     kle3; JAX: all candidates in one vmap, the first accepted picked.

Usage: python cycle_peers.py EXPORT.json [--reps N] [--only numpy|jax] [--json]
Prints the check (max relative differences to kle3) and the median µs per cycle of each peer.
"""
import argparse
import json
import statistics
import sys
import time

import numpy as np

# lax.scan unrolling: 1, 4, 10 and 25 measured on the cart cycle; 1 was fastest (1.94 ms vs 1.96,
# 2.02, 2.29).
UNROLL = 1





def load(path):
    d = json.load(open(path))
    m, c, s = d["model"], d["coverage"], d["settings"]
    a = lambda x: np.array(x, dtype=np.float64)
    prob = dict(
        h=m["h"], dt=m["dt"], x0=a(m["x0"]), phi_x=a(m["phi_x"]), phi_u=a(m["phi_u"]),
        phi_0=a(m["phi_0"]), h_u=a(m["h_u"]), k=a(m["k"]), offset=a(m["offset"]),
        lo=a(m["u_lower"]), hi=a(m["u_upper"]), v_p=a(m["v_p"]), v_c=a(m["v_centre"]),
        idx=np.array(c["domain_states"], dtype=np.int64), l_inv=a(c["l_inv"]),
        s_w=a(c["samples_whitened"]), p=a(c["p"]),
        m_w=a(c["memory_whitened"]).reshape(-1, len(c["domain_states"])),
        w_kl=c["kl_weight"], r=a(s["r_diag"]), beta_max=s["beta_max"], hold=s["hold"],
        mig_threshold=s["mig_threshold"], armijo=s["armijo"],
        limits=[(int(i), lo, hi) for i, lo, hi in s["state_limits"]],
    )
    if s["tau_rule"] != "argmin" or s["tau_penalty"] != 0.0:
        sys.exit("cycle_peers: only tau_rule = argmin without a penalty is implemented")
    # λ candidates in whole steps, as kle3's line search forms them (before clamping to H − τ).
    lam, cands = min(s["lambda0"], s["lambda_max"]), []
    for _ in range(s["k_max"]):
        cands.append(lam)
        lam *= s["omega"]
    prob["lambdas"] = cands
    return prob, d["kle3"]


def candidate_steps(prob, k_tau):
    out, last = [], 0
    for lam in prob["lambdas"]:
        st = min(max(int(round(lam / prob["dt"])), 1), prob["h"] - k_tau)
        if st == last:
            continue
        last = st
        out.append(st)
        if st == 1:
            break
    return out


# ------------------------------------------------------------------------------------------
# NumPy
# ------------------------------------------------------------------------------------------
class NumpyCycle:
    def __init__(self, prob):
        self.P = prob
        self.limit_idx = np.array([i for i, _, _ in prob["limits"]], dtype=np.int64)
        self.limit_lo = np.array([lo for _, lo, _ in prob["limits"]])
        self.limit_hi = np.array([hi for _, _, hi in prob["limits"]])

    def mu(self, x):
        P = self.P
        return np.clip(P["offset"] - P["k"] @ x, P["lo"], P["hi"])

    def step(self, x, u):
        P = self.P
        return P["phi_x"] @ x + P["phi_u"] @ u + P["phi_0"]

    def V(self, x):
        d = x - self.P["v_c"]
        return d @ self.P["v_p"] @ d

    def whiten(self, xs):
        P = self.P
        return xs[:, P["idx"]] @ P["l_inv"].T

    def kl(self, vw, grad=False):
        """D_KL for whitened points vw (H×d) and the memory; with grad, ∂(w D)/∂ṽ_k too."""
        P = self.P
        pts = np.vstack([P["m_w"], vw])
        diff = P["s_w"][:, None, :] - pts[None, :, :]          # N × (M+H) × d
        e = -0.5 * np.einsum("jkd,jkd->jk", diff, diff)
        mx = e.max(axis=1, keepdims=True)
        ln_q_big = mx[:, 0] + np.log(np.exp(e - mx).sum(axis=1))
        m2 = ln_q_big.max()
        ln_q = ln_q_big - (m2 + np.log(np.exp(ln_q_big - m2).sum()))
        p = P["p"]
        D = float(np.sum(p * (np.log(p) - ln_q)))
        if not grad:
            return D
        q = np.exp(ln_q)
        wjk = np.exp(e - ln_q_big[:, None])[:, P["m_w"].shape[0]:]      # N × H
        cjk = (q - p)[:, None] * wjk
        g = np.einsum("jk,jkd->kd", cjk, diff[:, P["m_w"].shape[0]:, :])  # H × d
        return D, P["w_kl"] * g

    def rollout(self, x0, k_tau=None, steps=0, delta=None):
        """x_0..x_H, μ_0..μ_{H−1}; with a window, J = +∞ (returned as None) on a refusal."""
        P = self.P
        h = P["h"]
        xs = np.empty((h + 1, x0.size))
        mus = np.empty((h, P["lo"].size))
        xs[0] = x0
        beta = -np.inf
        u_hold = None
        for k in range(h):
            mu = self.mu(xs[k])
            mus[k] = mu
            u = mu
            inw = k_tau is not None and k_tau <= k < k_tau + steps
            if inw:
                base = u_hold if P["hold"] and u_hold is not None else mu
                if P["hold"] and u_hold is None:
                    u_hold = mu
                u = np.clip(base + delta, P["lo"], P["hi"])
            xs[k + 1] = self.step(xs[k], u)
            if k_tau is not None and k >= k_tau and len(self.limit_idx):
                xn = xs[k + 1][self.limit_idx]
                if np.any(~((xn >= self.limit_lo) & (xn <= self.limit_hi))):
                    return None, None, beta
            if inw:
                rate = (self.V(xs[k + 1]) - self.V(self.step(xs[k], mu))) / P["dt"]
                beta = max(beta, rate)
                if P["beta_max"] is not None and rate > P["beta_max"]:
                    return None, None, beta
        return xs, mus, beta

    def objective(self, xs):
        return self.P["w_kl"] * self.kl(self.whiten(xs[1:]))

    def capped(self, g, lo, hi, c):
        P = self.P
        r, bmax = P["r"], P["beta_max"]
        d = lambda nu: np.clip(-(g + nu * c) / r, lo, hi)
        if bmax is None or c @ d(0.0) <= bmax:
            return d(0.0)
        a, b = 0.0, 1.0
        while c @ d(b) > bmax and b < 1e300:
            b *= 2.0
        for _ in range(200):
            m = 0.5 * (a + b)
            if m == a or m == b:
                break
            a, b = (m, b) if c @ d(m) > bmax else (a, m)
        return d(b)

    def cycle(self, x0):
        P = self.P
        h, dt = P["h"], P["dt"]
        xs, mus, _ = self.rollout(x0)
        vw = self.whiten(xs[1:])
        D, gv = self.kl(vw, grad=True)
        j0 = P["w_kl"] * D
        # Adjoint: ρ_k = Φ_xᵀρ_{k+1} + μ_xᵀΦ_uᵀρ_{k+1} + Πᵀ L⁻ᵀ gv_k.
        pull = np.zeros((h + 1, x0.size))
        pull[1:, P["idx"]] = gv @ P["l_inv"]
        rho = np.empty((h + 1, x0.size))
        rho[h] = pull[h]
        g = np.empty((h, P["lo"].size))
        for k in range(h - 1, -1, -1):
            w = rho[k + 1]
            uu = P["offset"] - P["k"] @ xs[k]
            free = (uu > P["lo"]) & (uu < P["hi"])
            bu = P["phi_u"].T @ w
            rho[k] = P["phi_x"].T @ w - P["k"].T @ (bu * free) + pull[k]
            g[k] = P["h_u"].T @ w
        lo = P["lo"] - mus
        hi = P["hi"] - mus
        delta = np.clip(-g / P["r"], lo, hi)
        mig = np.einsum("ki,ki->k", g, delta)
        k_tau = int(np.argmin(mig))
        out = dict(j0=j0, kl=D, mig=mig, k_tau=k_tau)
        cvec = P["h_u"].T @ (2.0 * P["v_p"] @ (xs[k_tau] - P["v_c"]))
        d_tau = self.capped(g[k_tau], lo[k_tau], hi[k_tau], cvec)
        mig_tau = float(g[k_tau] @ d_tau)
        out.update(mig_tau=mig_tau, delta_norm=float(np.linalg.norm(d_tau)), lam=0.0, j_lambda=j0)
        if not np.isfinite(mig_tau) or mig_tau >= -P["mig_threshold"]:
            return out
        trials = 0
        for st in candidate_steps(P, k_tau):
            trials += 1
            txs, _, beta = self.rollout(x0, k_tau, st, d_tau)
            if txs is None:
                continue
            j = self.objective(txs)
            lam = st * dt
            if np.isfinite(j) and j - j0 < P["armijo"] * lam * mig_tau and (
                P["beta_max"] is None or max(beta, 0.0) <= P["beta_max"]
            ):
                out.update(lam=lam, j_lambda=j)
                break
        out["trials"] = trials
        return out


# ------------------------------------------------------------------------------------------
# JAX
# ------------------------------------------------------------------------------------------
def jax_cycle(prob):
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    P = {k: (jnp.asarray(v) if isinstance(v, np.ndarray) else v) for k, v in prob.items()}
    h, dt = prob["h"], prob["dt"]
    m_count = prob["m_w"].shape[0]
    lim_idx = jnp.array([i for i, _, _ in prob["limits"]], dtype=jnp.int32)
    lim_lo = jnp.array([lo for _, lo, _ in prob["limits"]])
    lim_hi = jnp.array([hi for _, _, hi in prob["limits"]])
    bmax = prob["beta_max"] if prob["beta_max"] is not None else jnp.inf

    def mu(x):
        return jnp.clip(P["offset"] - P["k"] @ x, P["lo"], P["hi"])

    def step(x, u):
        return P["phi_x"] @ x + P["phi_u"] @ u + P["phi_0"]

    def V(x):
        d = x - P["v_c"]
        return d @ P["v_p"] @ d

    def kl(vw, s_w, p, m_w):
        pts = jnp.concatenate([m_w, vw])
        diff = s_w[:, None, :] - pts[None, :, :]
        e = -0.5 * jnp.sum(diff * diff, axis=-1)
        ln_qb = jax.scipy.special.logsumexp(e, axis=1)
        ln_q = ln_qb - jax.scipy.special.logsumexp(ln_qb)
        return jnp.sum(p * (jnp.log(p) - ln_q))

    def nominal_j(eps, x0, s_w, p, m_w):
        # x_k ← x_k + ε_k: ∂J/∂ε_k at ε = 0 is ρ_k = dJ/dx_k.
        def body(x, e):
            x = x + e
            m = mu(x)
            return step(x, m), (x, m)
        xh, (xs, mus) = jax.lax.scan(body, x0, eps[:-1], unroll=UNROLL)
        xh = xh + eps[-1]
        xs = jnp.concatenate([xs, xh[None]])
        vw = xs[1:, P["idx"]] @ P["l_inv"].T
        return P["w_kl"] * kl(vw, s_w, p, m_w), (xs, mus)

    def trial(steps, k_tau, delta, x0, s_w, p, m_w):
        u_hold = None

        def body(carry, k):
            x, beta, bad, u_h = carry
            m = mu(x)
            inw = (k >= k_tau) & (k < k_tau + steps)
            u_h = jnp.where(k == k_tau, m, u_h)
            base = u_h if prob["hold"] else m
            u = jnp.where(inw, jnp.clip(base + delta, P["lo"], P["hi"]), m)
            xn = step(x, u)
            rate = (V(xn) - V(step(x, m))) / dt
            beta = jnp.where(inw, jnp.maximum(beta, rate), beta)
            out = jnp.any(~((xn[lim_idx] >= lim_lo) & (xn[lim_idx] <= lim_hi))) if len(prob["limits"]) else False
            bad = bad | ((k >= k_tau) & out) | (inw & (rate > bmax))
            return (xn, beta, bad, u_h), xn

        init = (x0, -jnp.inf, jnp.array(False), jnp.zeros_like(P["lo"]))
        (xh, beta, bad, _), xs = jax.lax.scan(body, init, jnp.arange(h), unroll=UNROLL)
        vw = xs[:, P["idx"]] @ P["l_inv"].T
        j = P["w_kl"] * kl(vw, s_w, p, m_w)
        return jnp.where(bad, jnp.inf, j), beta

    def capped(g, lo, hi, c):
        # Exact, as kle3: c·δ(ν) is piecewise linear in ν with breakpoints where a component
        # meets a bound; evaluate it at every breakpoint at once and interpolate on the segment
        # that holds β_max (no sequential loop).
        d = lambda nu: jnp.clip(-(g + nu * c) / P["r"], lo, hi)
        f = lambda nu: c @ d(nu)
        with_c = c != 0.0
        bp = jnp.concatenate([(-P["r"] * lo - g) / jnp.where(with_c, c, 1.0),
                              (-P["r"] * hi - g) / jnp.where(with_c, c, 1.0)])
        ok = jnp.concatenate([with_c & jnp.isfinite(lo), with_c & jnp.isfinite(hi)]) & (bp > 0.0)
        bp = jnp.sort(jnp.where(ok, bp, jnp.inf))
        nus = jnp.concatenate([jnp.zeros(1), bp])
        fs = jax.vmap(f)(jnp.where(jnp.isfinite(nus), nus, 0.0))
        fs = jnp.where(jnp.isfinite(nus), fs, -jnp.inf)
        i = jnp.argmax(fs <= bmax)              # first point at or below the cap (≥ 1 if capped)
        i = jnp.maximum(i, 1)
        n0, n1, f0, f1 = nus[i - 1], nus[i], fs[i - 1], fs[i]
        nu = jnp.where(f1 < f0, n0 + (bmax - f0) * (n1 - n0) / (f1 - f0), n1)
        need = f(0.0) > bmax
        dt_ = d(jnp.maximum(nu, n0))
        rate = c @ dt_
        dt_ = jnp.where(rate > bmax, dt_ * jnp.minimum(bmax / rate, 1.0), dt_)
        return jnp.where(need, dt_, d(0.0))

    # Candidate window lengths depend on τ (clamped to H − τ): formed inside from the λ list.
    lam_steps = jnp.array([max(int(round(l / dt)), 1) for l in prob["lambdas"]])

    @jax.jit
    def cycle(x0, s_w, p, m_w):
        eps = jnp.zeros((h + 1, x0.size))
        (j0, (xs, mus)), rho = jax.value_and_grad(nominal_j, has_aux=True)(eps, x0, s_w, p, m_w)
        g = rho[1:] @ P["h_u"]
        lo = P["lo"] - mus
        hi = P["hi"] - mus
        delta = jnp.clip(-g / P["r"], lo, hi)
        mig = jnp.sum(g * delta, axis=1)
        k_tau = jnp.argmin(mig)
        cvec = P["h_u"].T @ (2.0 * P["v_p"] @ (xs[k_tau] - P["v_c"]))
        d_tau = capped(g[k_tau], lo[k_tau], hi[k_tau], cvec)
        mig_tau = g[k_tau] @ d_tau
        steps = jnp.clip(lam_steps, 1, h - k_tau)
        js, betas = jax.vmap(trial, in_axes=(0, None, None, None, None, None, None))(
            steps, k_tau, d_tau, x0, s_w, p, m_w)
        lam = steps * dt
        ok = jnp.isfinite(js) & (js - j0 < prob["armijo"] * lam * mig_tau) & (jnp.maximum(betas, 0.0) <= bmax)
        ok = ok & (mig_tau < -prob["mig_threshold"])
        first = jnp.argmax(ok)
        any_ok = jnp.any(ok)
        return dict(j0=j0, mig=mig, k_tau=k_tau, mig_tau=mig_tau, delta_norm=jnp.linalg.norm(d_tau),
                    lam=jnp.where(any_ok, lam[first], 0.0), j_lambda=jnp.where(any_ok, js[first], j0))

    args = (P["x0"], P["s_w"], P["p"], P["m_w"])
    run = lambda: jax.block_until_ready(cycle(*args))
    return run


def rel(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


def check(name, out, ref):
    worst = {
        "j0": rel(out["j0"], ref["j0"]),
        "mig": rel(out["mig"], ref["mig"]),
        "mig_tau": rel(out["mig_tau"], ref["mig_tau"]),
        "delta_norm": rel(out["delta_norm"], ref["delta_norm"]),
        "lambda": rel(out["lam"], ref["lambda"]),
        "j_lambda": rel(out["j_lambda"], ref["j_lambda"]),
    }
    return worst


# The largest relative difference to kle3's numbers at which the peers reproduce its cycle.
TOL = 1e-7  # the messages below say "1e-7"


def disagreements(checks):
    """The quantities beyond TOL in {peer: check(...)}, as "peer quantity value" strings."""
    return [f"{n} {k} {v:.1e}" for n, c in checks.items() for k, v in c.items() if not v < TOL]


def timeit(f, reps):
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        ts.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("export")
    ap.add_argument("--reps", type=int, default=50)
    ap.add_argument("--only", choices=["numpy", "jax"])
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    prob, ref = load(a.export)
    res = {}
    if a.only in (None, "numpy"):
        nc = NumpyCycle(prob)
        out = nc.cycle(prob["x0"])
        res["numpy"] = dict(check=check("numpy", out, ref),
                            us=timeit(lambda: nc.cycle(prob["x0"]), max(3, a.reps // 10)))
    if a.only in (None, "jax"):
        run = jax_cycle(prob)
        out = {k: np.asarray(v) for k, v in run().items()}
        res["jax"] = dict(check=check("jax", out, ref), us=timeit(run, a.reps))
    bad = disagreements({n: r["check"] for n, r in res.items()})
    if a.json:
        print(json.dumps(res))
    else:
        for n, r in res.items():
            c = ", ".join(f"{k} {v:.1e}" for k, v in r["check"].items())
            print(f"{n}: median {r['us']:.1f} µs per cycle; max relative difference to kle3: {c}")
    if bad:
        print("cycle_peers: the peers do not reproduce kle3's cycle (tolerance 1e-7): " + "; ".join(bad))
        sys.exit(1)


if __name__ == "__main__":
    main()
