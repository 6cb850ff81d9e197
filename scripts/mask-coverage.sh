#!/usr/bin/env bash
# Mask coverage on synthetic walking rooms, per object (`sfgslam eval masks`): every
# mover's share of frames covered (>= half its visible pixels masked) and its longest
# run of misses, and the highest share of frames in which a static object is flagged.
# The masks issue's acceptance: movers >= 0.97, runs <= 3, statics < 0.05.
#
# Usage: scripts/mask-coverage.sh [OUT] [-- MASKS-OPTIONS...]
#   PRESETS="walking_xyz walking_rpy" SEEDS="200 201" FRAMES=150 JOBS=2 (defaults below)
#   MASKS-OPTIONS go to `sfgslam masks` (default: the ground-truth instances; add
#   `--embedded` to use the embedded models instead).
# Writes OUT/table.md and prints it. Seeds 300-307 were never used while tuning the
# masks (tuning used walking_xyz seed 100, walking_rpy seed 206 and the README's
# earlier tables seeds 200-211).
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-mask_coverage}")"
shift || true
[ "${1:-}" = "--" ] && shift
presets="${PRESETS:-walking_xyz walking_static walking_rpy walking_halfsphere walking_varied}"
seeds="${SEEDS:-300 301 302 303 304 305 306 307}"
frames="${FRAMES:-150}"
jobs="${JOBS:-2}"
embedded=0
extra=()
for a in "$@"; do
  if [ "$a" = "--embedded" ]; then embedded=1; else extra+=("$a"); fi
done
. scripts/lib.sh
bin="$(sfgslam_bin)"
mkdir -p "$out"

one() {
  local preset=$1 seed=$2
  local seq="$out/data/${preset}_s$seed" masks="$out/masks/${preset}_s$seed"
  render_tum "$bin" "$seq" "$preset" "$seed" "$frames"
  local inst=(--instances "$seq/gt/instances")
  [ "$embedded" = 1 ] && inst=()
  "$bin" masks --settings "$seq/settings.yaml" --sequence "$seq" --format tum \
    --associations "$seq/associations.txt" "${inst[@]}" "${extra[@]}" --out "$masks" >/dev/null
  "$bin" eval masks "$seq/gt" "$masks" > "$masks.txt"
}
export -f one render_tum
export out bin frames embedded
n=0
for preset in $presets; do
  for seed in $seeds; do
    one "$preset" "$seed" &
    n=$((n + 1))
    if [ "$n" -ge "$jobs" ]; then wait -n; n=$((n - 1)); fi
  done
done
wait

{
  echo "| sequence | lowest mover coverage | longest miss run | highest static flag share |"
  echo "|---|---:|---:|---:|"
  for preset in $presets; do
    for seed in $seeds; do
      line=$(tail -1 "$out/masks/${preset}_s$seed.txt")
      cov=$(sed -E 's/.*lowest coverage ([0-9.]+).*/\1/' <<<"$line")
      run=$(sed -E 's/.*longest miss run ([0-9]+).*/\1/' <<<"$line")
      flag=$(sed -E 's/.*highest flag share ([0-9.]+).*/\1/' <<<"$line")
      echo "| $preset s$seed | $cov | $run | $flag |"
    done
  done
} | tee "$out/table.md"
