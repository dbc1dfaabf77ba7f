"""kle3's control cycle against the JAX and NumPy cycles of tools/bench/cycle_peers.py in short
bursts, alternated, each kle3 burst paired with the peer bursts just before and after it.

Why: on this project's 2-core VMs every program's speed switches between a fast and a slow mode
every 0.1–1 s, whatever the program (on one core, kle3's 1000-cycle blocks of one 40 000-cycle
run near 54–58 µs or near 62–70 µs; JAX's 100-call blocks of one process between 1.42 and
2.38 ms), and with two threads each core is in its own mode. A side's median over whole rounds
of seconds then says which mode the round met as much as how fast the code is, and two sides
timed seconds apart can meet different modes. Bursts of ≈ 0.06 s alternated, a kle3 burst
compared with the mean of the peer's bursts on either side of it, are closer in time; but the
modes are only partly shared between the sides (rank correlation 0.41 between a kle3 burst and
its neighbouring JAX bursts over 80 pairs), so a run where one side stays fast and the other
does not still shows in the ratio — read the pairs below 30× with the median.

Usage (the venv of tools/bench/run.sh, which calls it; from the root of a kle3 checkout):
    python paired.py EXPORT.json KLE3 CONFIG [--pairs N] [--kle3-cycles C] [--jax-calls J]
                     [--numpy-calls M]
EXPORT.json is what `KLE3 bench CONFIG --export` writes; the peers are checked against it first
(exit 1 beyond 1e-7 relative, as in cycle_peers.py). Placement: each side at its better one in
run.sh's rounds — the peers in this process pinned to CPU 0 (XLA's and BLAS's pools are faster on
one core here: JAX ≈ 1.4–2.2 ms pinned against 1.7–2.8 ms unpinned), kle3 as the OS schedules
its two threads (unpinned ≈ 41–67 µs against 56–68 µs on one core). Each burst's figure is the
median of its calls (kle3: `bench --json`'s median_us; its ≈ 20 ms start-up is not in it).
Prints the per-pair ratios' median and 10–90 % range; the last line is what the README quotes.
With --modes, first the evidence for the modes, both sides on one thread pinned to CPU 0 (so
that only the core's speed varies): the medians of 1000-cycle blocks of one kle3 run of 40 000
cycles (`bench --set explore.threads=1 --trace`) and of 30 blocks of 100 JAX calls.
"""
import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile

ALL_CPUS = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None


def pin_to_cpu0():
    """Pins this process (and the threads XLA and BLAS start later) to CPU 0 where possible."""
    if ALL_CPUS and 0 in ALL_CPUS and len(ALL_CPUS) > 1:
        os.sched_setaffinity(0, {0})
        return True
    return False


def burst(f, calls):
    """The median µs of `calls` calls of f (cycle_peers.timeit; imported after pin_to_cpu0,
    as its numpy import starts BLAS's threads)."""
    import cycle_peers

    return cycle_peers.timeit(f, calls)


def kle3_burst(kle3, cfg, cycles, unpin):
    # kle3 unpinned: `taskset` gives its child every CPU back (a preexec_fn would fork this
    # multithreaded process).
    out = subprocess.run(
        unpin + [kle3, "bench", cfg, "--cycles", str(cycles), "--json"],
        capture_output=True, text=True,
    )
    if out.returncode != 0:
        sys.exit(f"paired: {kle3} bench {cfg}: {out.stderr.strip()}")
    return json.loads(out.stdout)["median_us"]


def modes(kle3, cfg, jax_run):
    """Block medians of one long run of each side on one thread (this process's CPU 0)."""
    with tempfile.TemporaryDirectory() as d:
        trace = os.path.join(d, "trace.csv")
        out = subprocess.run(
            [kle3, "bench", cfg, "--cycles", "40000", "--set", "explore.threads=1", "--trace", trace],
            capture_output=True, text=True,
        )
        if out.returncode != 0:
            sys.exit(f"paired: {kle3} bench {cfg} --trace: {out.stderr.strip()}")
        with open(trace) as f:
            wall = [float(r["wall_us"]) for r in csv.DictReader(f)]
    blocks = [statistics.median(wall[b:b + 1000]) for b in range(0, len(wall), 1000)]
    print("  modes: kle3, medians of 1000-cycle blocks of one 40 000-cycle run on one thread [µs]: "
          + " ".join("%.0f" % x for x in blocks))
    blocks = [burst(jax_run, 100) for _ in range(30)]
    print("  modes: JAX, medians of 30 blocks of 100 calls in one process [µs]: "
          + " ".join("%.0f" % x for x in blocks))


def quantiles(xs):
    s = sorted(xs)
    at = lambda q: s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]
    return statistics.median(s), at(0.1), at(0.9)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("export")
    ap.add_argument("kle3")
    ap.add_argument("config")
    ap.add_argument("--pairs", type=int, default=40)
    ap.add_argument("--kle3-cycles", type=int, default=1000)
    ap.add_argument("--jax-calls", type=int, default=40)
    ap.add_argument("--numpy-calls", type=int, default=3)
    ap.add_argument("--raw", action="store_true", help="print every burst's median too")
    ap.add_argument("--modes", action="store_true", help="first time one long run of each side")
    a = ap.parse_args()
    if a.pairs < 1 or a.kle3_cycles < 1 or a.jax_calls < 1 or a.numpy_calls < 1:
        sys.exit("paired: --pairs, --kle3-cycles, --jax-calls and --numpy-calls must be ≥ 1")
    pinned = pin_to_cpu0()
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    unpin = []
    if pinned:
        cpus = ",".join(str(c) for c in sorted(ALL_CPUS))
        if subprocess.run(["taskset", "-c", cpus, "true"], capture_output=True).returncode != 0:
            sys.exit("paired: taskset is needed to run kle3 unpinned from a pinned process")
        unpin = ["taskset", "-c", cpus]
    import cycle_peers as cp
    import numpy as np

    prob, ref = cp.load(a.export)
    nc = cp.NumpyCycle(prob)
    jax_run = cp.jax_cycle(prob)
    outs = {"numpy": nc.cycle(prob["x0"]), "jax": {k: np.asarray(v) for k, v in jax_run().items()}}
    bad = cp.disagreements({n: cp.check(n, o, ref) for n, o in outs.items()})
    if bad:
        sys.exit("paired: the peers do not reproduce kle3's cycle (tolerance 1e-7): "
                 + "; ".join(bad))
    numpy_run = lambda: nc.cycle(prob["x0"])
    if a.modes:
        modes(a.kle3, a.config, jax_run)
    # Warm-up: one burst of each, not counted.
    burst(jax_run, a.jax_calls)
    burst(numpy_run, a.numpy_calls)
    kle3_burst(a.kle3, a.config, a.kle3_cycles, unpin)
    # The sequence J₀ K₀ N₀ J₁ K₁ N₁ … J_n: K_i is paired with the mean of J_i and J_{i+1} and of
    # N_{i−1} and N_i (N₀ alone for i = 0).
    js, ks, ns = [burst(jax_run, a.jax_calls)], [], []
    for _ in range(a.pairs):
        ks.append(kle3_burst(a.kle3, a.config, a.kle3_cycles, unpin))
        ns.append(burst(numpy_run, a.numpy_calls))
        js.append(burst(jax_run, a.jax_calls))
    r_jax = [0.5 * (js[i] + js[i + 1]) / ks[i] for i in range(a.pairs)]
    r_np = [(0.5 * (ns[i - 1] + ns[i]) if i > 0 else ns[0]) / ks[i] for i in range(a.pairs)]
    f = lambda xs: "%.1f–%.1f" % (min(xs), max(xs))
    print(f"{a.config}: {a.pairs} kle3 bursts of {a.kle3_cycles} cycles (unpinned), each between "
          f"bursts of {a.jax_calls} JAX and {a.numpy_calls} NumPy calls "
          f"({'pinned to CPU 0' if pinned else 'unpinned'})")
    print(f"  burst medians: kle3 {f(ks)} µs (median {statistics.median(ks):.1f}), "
          f"JAX {f(js)} µs (median {statistics.median(js):.1f}), "
          f"NumPy {f(ns)} µs (median {statistics.median(ns):.1f})")
    (mj, lj, hj), (mn, ln, hn) = quantiles(r_jax), quantiles(r_np)
    print(f"  per-pair ratios, 10–90 %: JAX {lj:.1f}–{hj:.1f}x, NumPy {ln:.1f}–{hn:.1f}x; "
          f"pairs below 30x JAX: {sum(r < 30 for r in r_jax)} of {a.pairs}")
    if a.raw:
        print("  raw: J " + " ".join("%.0f" % x for x in js))
        print("  raw: K " + " ".join("%.1f" % x for x in ks))
        print("  raw: N " + " ".join("%.0f" % x for x in ns))
    print(f"paired (peer/kle3, median of the per-pair ratios): JAX {mj:.1f}x, NumPy {mn:.1f}x")


if __name__ == "__main__":
    main()
