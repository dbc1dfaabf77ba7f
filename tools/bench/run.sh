#!/bin/bash
# The control cycle of an experiment against NumPy and jitted JAX implementations of the same
# cycle (tools/bench/cycle_peers.py), at the experiment's own size, on this machine.
# Usage, from the root of a kle3 checkout:
#   bash tools/bench/run.sh [EXPERIMENT.toml]     (default: examples/cart_double_pendulum.toml)
# Steps: builds kle3 (release); makes a venv with numpy and jax once per machine
# (${XDG_CACHE_HOME:-~/.cache}/kle3-peers-venv); `kle3 bench --export` writes one cycle's data and
# kle3's results; the peers reproduce them (exit 1 if they differ by more than 1e-7 relative, so
# the timings compare the same work); then ROUNDS (3) rounds of: kle3 bench (2000 cycles), the JAX
# cycle (200 calls), the NumPy cycle (200 calls), in turn, so that all sides see the machine in
# the same state, each side once as the OS schedules it and once pinned to CPU 0 (`taskset -c 0`,
# where taskset exists): XLA's and BLAS's thread pools can be slower on two shared cores than on
# one (JAX here: ≈ 2.0 ms unpinned, ≈ 1.4 ms pinned), so each side is timed at its best of the
# two. Prints each side's median of the round medians per placement and the ratios of the bests;
# per placement also the median of the per-round ratios and the ratios of each side's fastest round
# (ROUNDS=7 or more makes these meaningful on a machine that changes speed). Then PAIRS (40)
# paired bursts (tools/bench/paired.py): kle3 bursts of 1000 cycles alternated with JAX and NumPy
# bursts of ≈ 0.06 s, each kle3 burst against the peer bursts on either side of it — closer in
# time than the rounds under speed modes that switch every 0.1–1 s, though the two sides share
# those modes only in part (paired.py says more).
# Only experiments with a linear planning model and an LQR policy, no task cost, are covered
# (what `kle3 bench --export` accepts; it says why otherwise).
set -eu
cfg=${1:-examples/cart_double_pendulum.toml}
rounds=${ROUNDS:-3}
pairs=${PAIRS:-40}
here=$(cd "$(dirname "$0")" && pwd)
venv=${XDG_CACHE_HOME:-$HOME/.cache}/kle3-peers-venv
if ! "$venv/bin/python" -c 'import numpy, jax' 2>/dev/null; then
  python3 -m venv "$venv" && "$venv/bin/pip" install -q "numpy>=2,<3" "jax>=0.4,<1" >/dev/null \
    || { echo "tools/bench: cannot install numpy and jax into $venv"; exit 1; }
fi
cargo build --release --quiet
kle3=target/release/kle3
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
"$kle3" bench "$cfg" --cycles 200 --export "$tmp/cycle.json" >/dev/null
"$venv/bin/python" "$here/cycle_peers.py" "$tmp/cycle.json" --reps 3 | sed 's/^/check: /'
pin=()
if command -v taskset >/dev/null && taskset -c 0 true 2>/dev/null; then pin=(taskset -c 0); fi
places=(free)
[ ${#pin[@]} -gt 0 ] && places+=(pinned)
for ((r = 1; r <= rounds; r++)); do
  for place in "${places[@]}"; do
    run=()
    [ "$place" = pinned ] && run=("${pin[@]}")
    "${run[@]}" "$kle3" bench "$cfg" --cycles 2000 --json >"$tmp/kle3.$place.$r.json"
    "${run[@]}" "$venv/bin/python" "$here/cycle_peers.py" "$tmp/cycle.json" --only jax --reps 200 --json >"$tmp/jax.$place.$r.json"
    "${run[@]}" "$venv/bin/python" "$here/cycle_peers.py" "$tmp/cycle.json" --only numpy --reps 200 --json >"$tmp/numpy.$place.$r.json"
  done
done
python3 - "$tmp" "$rounds" "$cfg" "${places[@]}" <<'PY'
import json, statistics, sys
tmp, rounds, cfg, places = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:]
load = lambda side, place, r: json.load(open(f"{tmp}/{side}.{place}.{r}.json"))
us = {
    "kle3": lambda d: d["median_us"],
    "jax": lambda d: d["jax"]["us"],
    "numpy": lambda d: d["numpy"]["us"],
}
h = load("kle3", places[0], 1)["horizon_steps"]
print(f"{cfg}: H = {h} steps; medians over {rounds} rounds (each a median of its calls),")
print("  unpinned ('free') and pinned to CPU 0 ('pinned'); each side's best of the two is compared")
fmt = lambda xs: ", ".join("%.1f" % x for x in xs)
best = {}
for side, name in [("kle3", "kle3"), ("jax", "JAX"), ("numpy", "NumPy")]:
    for place in places:
        rs = [us[side](load(side, place, r)) for r in range(1, rounds + 1)]
        m = statistics.median(rs)
        best[side] = min(best.get(side, m), m)
        print(f"  {name:6} {place:6} {m:10.1f} µs   (rounds: {fmt(rs)})")
ku, ju, nu = best["kle3"], best["jax"], best["numpy"]
print(f"  best: kle3 {ku:.1f} µs, JAX {ju:.1f} µs, NumPy {nu:.1f} µs")
# On a machine whose speed changes every few seconds the medians of rounds compare modes as
# much as code: two more views of the same rounds, each placement on its own.
for place in places:
    per = {side: [us[side](load(side, place, r)) for r in range(1, rounds + 1)] for side in us}
    by_round = [
        (j / k, n / k) for k, j, n in zip(per["kle3"], per["jax"], per["numpy"])
    ]
    mj = statistics.median(r[0] for r in by_round)
    mn = statistics.median(r[1] for r in by_round)
    fk, fj, fn = min(per["kle3"]), min(per["jax"]), min(per["numpy"])
    print(
        f"  {place}: median of the per-round ratios JAX {mj:.1f}x, NumPy {mn:.1f}x; "
        f"fastest round of each side: kle3 {fk:.1f}, JAX {fj:.1f}, NumPy {fn:.1f} µs "
        f"(JAX {fj / fk:.1f}x, NumPy {fn / fk:.1f}x)"
    )
print(f"cycle-peers (peer/kle3, higher is better): JAX {ju / ku:.1f}x, NumPy {nu / ku:.1f}x")
PY
"$venv/bin/python" "$here/paired.py" "$tmp/cycle.json" "$kle3" "$cfg" --pairs "$pairs"
