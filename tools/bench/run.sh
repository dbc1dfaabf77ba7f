#!/bin/bash
# The control cycle of an experiment against NumPy and jitted JAX implementations of the same
# cycle (tools/bench/cycle_peers.py), at the experiment's own size, on this machine.
# Usage, from the root of a kle3 checkout:
#   bash tools/bench/run.sh [EXPERIMENT.toml]     (default: examples/cart_double_pendulum.toml)
# Steps: builds kle3 (release); makes a venv with numpy and jax once per machine
# (${XDG_CACHE_HOME:-~/.cache}/kle3-peers-venv); `kle3 bench --export` writes one cycle's data and
# kle3's results; the peers reproduce them (exit 1 if they differ by more than 1e-7 relative, so
# the timings compare the same work); then ROUNDS (3) rounds of: kle3 bench (2000 cycles), the JAX
# cycle (200 calls), the NumPy cycle (20 calls), in turn, so that all sides see the machine in
# the same state. Prints each side's median of the round medians and the ratios.
# Only experiments with a linear planning model and an LQR policy, no task cost, are covered
# (what `kle3 bench --export` accepts; it says why otherwise).
set -eu
cfg=${1:-examples/cart_double_pendulum.toml}
rounds=${ROUNDS:-3}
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
for ((r = 1; r <= rounds; r++)); do
  "$kle3" bench "$cfg" --cycles 2000 --json >"$tmp/kle3.$r.json"
  "$venv/bin/python" "$here/cycle_peers.py" "$tmp/cycle.json" --only jax --reps 200 --json >"$tmp/jax.$r.json"
  "$venv/bin/python" "$here/cycle_peers.py" "$tmp/cycle.json" --only numpy --reps 200 --json >"$tmp/numpy.$r.json"
done
python3 - "$tmp" "$rounds" "$cfg" <<'PY'
import json, statistics, sys
tmp, rounds, cfg = sys.argv[1], int(sys.argv[2]), sys.argv[3]
k = [json.load(open(f"{tmp}/kle3.{r}.json")) for r in range(1, rounds + 1)]
j = [json.load(open(f"{tmp}/jax.{r}.json"))["jax"]["us"] for r in range(1, rounds + 1)]
n = [json.load(open(f"{tmp}/numpy.{r}.json"))["numpy"]["us"] for r in range(1, rounds + 1)]
ku = statistics.median(x["median_us"] for x in k)
ju, nu = statistics.median(j), statistics.median(n)
h = k[0]["horizon_steps"]
print(f"{cfg}: H = {h} steps; medians over {rounds} rounds (each a median of its calls)")
fmt = lambda xs: ", ".join("%.1f" % x for x in xs)
print(f"  kle3   {ku:10.1f} µs   (rounds: {fmt(x['median_us'] for x in k)})")
print(f"  JAX    {ju:10.1f} µs   (rounds: {fmt(j)})")
print(f"  NumPy  {nu:10.1f} µs   (rounds: {fmt(n)})")
print(f"cycle-peers (peer/kle3, higher is better): JAX {ju / ku:.1f}x, NumPy {nu / ku:.1f}x")
PY
