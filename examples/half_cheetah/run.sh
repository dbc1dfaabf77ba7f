#!/usr/bin/env bash
# The half-cheetah pipeline end to end (the paper's "Learning to Gallop"):
#   1. ARS learns a standing policy (stand.toml) and records its rollouts;
#   2. KL-E3 explores from it, planning on the least-squares model of those rollouts, against
#      the standing policy plus 20 % noise; each learns a GP (explore.toml);
#   3. the controller with KL weight 0 and a forward-speed cost plans on each GP, on the
#      least-squares model and on the world itself, from 5 initial states (gallop_*.toml);
#   4. figure (a): the data sets' smallest importance over time; figure (b): the integrated
#      forward velocity; summary.txt: every number with the stage times.
#
#   bash examples/half_cheetah/run.sh [OUT]      (OUT defaults to runs/half_cheetah)
#
# Stage files read stage 1 and 2 outputs from runs/half_cheetah/ (paths relative to the files):
# with another OUT the results go there and runs/half_cheetah/ holds the stages' inputs too.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-runs/half_cheetah}
KLE3=${KLE3:-target/release/kle3}
[ -x "$KLE3" ] || cargo build --release --quiet
EX=examples/half_cheetah
SUMMARY=$OUT/summary.txt
mkdir -p "$OUT"
: > "$SUMMARY.tmp"
stage() {
  local name=$1; shift
  local t0=$SECONDS
  "$@" | tee -a "$SUMMARY.tmp"
  echo "  [$name: $((SECONDS - t0)) s]" | tee -a "$SUMMARY.tmp"
}
stage stand "$KLE3" train $EX/stand.toml --out runs/half_cheetah/stand
stage explore "$KLE3" run $EX/explore.toml --out runs/half_cheetah/explore
for m in kle3 noise least_squares true; do
  stage "gallop_$m" "$KLE3" run $EX/gallop_$m.toml --out runs/half_cheetah/gallop_$m
done
stage figure_a "$KLE3" compare "$OUT/figure_a" --column min_delta --log \
  --title "(a) smallest importance δ of the GP's data set" \
  --series "KL-E3=runs/half_cheetah/explore:trajectory.csv" \
  --series "policy + 20 % noise=runs/half_cheetah/explore:baseline_noise.csv"
stage figure_b "$KLE3" compare "$OUT/figure_b" --column rootx --relative \
  --title "(b) integrated forward velocity" \
  --series "GP from KL-E3's data=runs/half_cheetah/gallop_kle3:trajectory.csv" \
  --series "GP from the noise data=runs/half_cheetah/gallop_noise:trajectory.csv" \
  --series "least-squares model=runs/half_cheetah/gallop_least_squares:trajectory.csv" \
  --series "true model (world)=runs/half_cheetah/gallop_true:trajectory.csv" \
  --series "standing policy alone=runs/half_cheetah/gallop_true:baseline_policy_only.csv"
mv "$SUMMARY.tmp" "$SUMMARY"
echo "pipeline: $SECONDS s; written $SUMMARY, $OUT/figure_a.svg, $OUT/figure_b.svg"
