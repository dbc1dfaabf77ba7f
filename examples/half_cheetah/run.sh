#!/usr/bin/env bash
# The half-cheetah pipeline end to end (the paper's "Learning to Gallop"):
#   1. ARS learns a standing policy (stand.toml) and records its rollouts;
#   2. KL-E3 explores from it, planning on the least-squares model of those rollouts, against
#      the standing policy plus 20 % noise, on 5 seeds; each run learns a GP (explore.toml);
#   3. the controller with KL weight 0 and a forward-speed cost plans on each GP (seed k's GP
#      from initial state k), on the least-squares model and on the world itself
#      (gallop_*.toml);
#   4. figure (a): the data sets' smallest importance over time; figure (b): the integrated
#      forward velocity; summary.txt: every stage's output and time.
#
#   bash examples/half_cheetah/run.sh [OUT [--set learner.… …]]
#
# OUT defaults to runs/half_cheetah; arguments after it go to the exploration stage (e.g.
# `--set 'learner.lengthscales=[…]'`). Stages find each other's files through --set, so any
# OUT works.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-runs/half_cheetah}
shift || true
KLE3=${KLE3:-target/release/kle3}
[ -x "$KLE3" ] || cargo build --release --quiet
EX=examples/half_cheetah
mkdir -p "$OUT"
O=$(cd "$OUT" && pwd)
: > "$O/summary.tmp"
stage() {
  local name=$1; shift
  local t0=$SECONDS
  "$@" | tee -a "$O/summary.tmp"
  echo "  [$name: $((SECONDS - t0)) s]" | tee -a "$O/summary.tmp"
}
LS="model.data=\"$O/stand/dataset.csv\""
POLICY="policy.file=\"$O/stand/policy.json\""
stage stand "$KLE3" train $EX/stand.toml --out "$O/stand"
stage explore "$KLE3" run $EX/explore.toml --out "$O/explore" --set "$LS" --set "$POLICY" "$@"
for k in 0 1 2 3 4; do
  for m in kle3 noise; do
    f=learned_model.json; [ $m = noise ] && f=learned_model_noise.json
    stage "gallop_$m seed $k" "$KLE3" run $EX/gallop_$m.toml --trials 1 --seed $k \
      --out "$O/gallop_$m/trial_0$k" --set "model.file=\"$O/explore/trial_0$k/$f\"" --set "$POLICY"
  done
done
stage gallop_least_squares "$KLE3" run $EX/gallop_least_squares.toml --out "$O/gallop_least_squares" \
  --set "$LS" --set "$POLICY"
stage gallop_true "$KLE3" run $EX/gallop_true.toml --out "$O/gallop_true" --set "$POLICY"
stage figure_a "$KLE3" compare "$O/figure_a" --column min_delta --log \
  --title "(a) smallest importance δ of the GP's data set" \
  --series "KL-E3=$O/explore:trajectory.csv" \
  --series "policy + 20 % noise=$O/explore:baseline_noise.csv"
for c in rooty rootz; do
  stage "exploration $c" "$KLE3" compare "$O/explore_$c" --column $c \
    --title "$c during the exploration" \
    --series "KL-E3=$O/explore:trajectory.csv" \
    --series "policy + 20 % noise=$O/explore:baseline_noise.csv"
done
stage figure_b "$KLE3" compare "$O/figure_b" --column rootx --relative \
  --title "(b) integrated forward velocity" \
  --series "GP from KL-E3's data=$O/gallop_kle3:trajectory.csv" \
  --series "GP from the noise data=$O/gallop_noise:trajectory.csv" \
  --series "least-squares model=$O/gallop_least_squares:trajectory.csv" \
  --series "true model (world)=$O/gallop_true:trajectory.csv" \
  --series "standing policy alone=$O/gallop_true:baseline_policy_only.csv"
mv "$O/summary.tmp" "$O/summary.txt"
echo "pipeline: $SECONDS s; written $O/summary.txt, $O/figure_a.svg, $O/figure_b.svg"
