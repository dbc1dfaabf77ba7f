#!/usr/bin/env python3
"""Two kle3 builds compared on one experiment in alternating short runs.

Usage, from the root of a kle3 checkout:
    python3 tools/bench/ab_builds.py OLD_KLE3 NEW_KLE3 [PAIRS=20] [CYCLES=300] [EXPERIMENT]
(default experiment: examples/cart_double_pendulum.toml). Runs `kle3 bench EXPERIMENT --cycles
CYCLES --json` with each binary in turn (the order swapped every pair), PAIRS times, and prints
per quantity (the whole cycle's median and each stage's) the median over the pairs of NEW/OLD
and its 10-90 % range. Settings of one build are better compared in one process with
`kle3 bench --against`; this is for code changes, whose builds cannot share a process, and its
ratios still straddle the machine's speed changes between the two runs of a pair.
"""
import json
import statistics
import subprocess
import sys

if len(sys.argv) < 3:
    sys.exit(__doc__)
old, new = sys.argv[1], sys.argv[2]
pairs = int(sys.argv[3]) if len(sys.argv) > 3 else 20
cycles = sys.argv[4] if len(sys.argv) > 4 else "300"
cfg = sys.argv[5] if len(sys.argv) > 5 else "examples/cart_double_pendulum.toml"
stages = ["rollout", "rollout_kl", "adjoint_kl", "adjoint", "mu_star", "line_search", "line_search_kl"]


def run(binary):
    out = subprocess.run(
        [binary, "bench", cfg, "--cycles", cycles, "--json"], capture_output=True, text=True
    )
    if out.returncode != 0:
        sys.exit(f"{binary}: {out.stderr.strip()}")
    j = json.loads(out.stdout)
    return {"cycle": j["median_us"], **{s: j["stage_medians"][f"{s}_us"] for s in stages}}


ratios = {k: [] for k in ["cycle", *stages]}
olds = {k: [] for k in ratios}
for i in range(pairs):
    if i % 2 == 0:
        a, b = run(old), run(new)
    else:
        b, a = run(new), run(old)
    for k in ratios:
        ratios[k].append(b[k] / a[k])
        olds[k].append(a[k])
print(f"{cfg}: {pairs} pairs of {cycles}-cycle runs; NEW/OLD per pair")
for k, r in ratios.items():
    r = sorted(r)
    lo, hi = r[int(0.1 * (len(r) - 1))], r[int(round(0.9 * (len(r) - 1)))]
    print(f"  {k:16} OLD median {statistics.median(olds[k]):8.2f} µs   NEW/OLD {statistics.median(r):.3f}  (10-90 %: {lo:.3f}-{hi:.3f})")
