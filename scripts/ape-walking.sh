#!/usr/bin/env bash
# RGB-D APE on synthetic walking rooms: `off`, semantic-flow with the ground-truth
# instances (the oracle), semantic-flow with the embedded models, and the same camera
# path with the movers left out (`synth --no-movers`, the reference the masks issue's
# acceptance compares with). Lockstep runs (--deterministic), so one run per cell.
#
# Usage: scripts/ape-walking.sh [OUT]
#   PRESETS="walking_xyz ..." SEEDS="204 205" FRAMES=150 JOBS=2 (defaults below)
#   VARIANTS="oracle still" runs only those columns (the others print "-")
#   DILATIONS="3 6 9" also runs the oracle with each mask dilation (`--dilation`) and
#   adds the range of its ratios to the no-movers run: how much a seed's ratio moves
#   when the mask's edge moves by a few pixels (the per-seed noise of this measure).
# Writes OUT/table.md (APE RMSE in cm) and prints it.
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-ape_walking}")"
presets="${PRESETS:-walking_xyz walking_static walking_rpy walking_halfsphere}"
seeds="${SEEDS:-204 205 206 207}"
frames="${FRAMES:-150}"
jobs="${JOBS:-2}"
variants="${VARIANTS:-off oracle embedded still}"
dilations="${DILATIONS:-}"
for d in $dilations; do variants="$variants oracle_d$d"; done
. scripts/lib.sh
bin="$(sfgslam_bin)"
mkdir -p "$out"

one() {
  local preset=$1 seed=$2 variant=$3
  local seq="$out/data/${preset}_s$seed" run="$out/runs/${preset}_s${seed}_$variant"
  local args=()
  case "$variant" in
    off) args=(--motion-removal off) ;;
    oracle) args=(--instances "$seq/gt/instances") ;;
    oracle_d*) args=(--instances "$seq/gt/instances" --dilation "${variant#oracle_d}") ;;
    embedded) args=() ;;
    still) seq="$out/data/${preset}_s${seed}_still"; args=(--motion-removal off) ;;
  esac
  [ -f "$run/ape.json" ] && return 0
  "$bin" run rgbd --settings "$seq/settings.yaml" --sequence "$seq" \
    --associations "$seq/associations.txt" --deterministic "${args[@]}" --out "$run" >/dev/null 2>&1 || true
  "$bin" eval ape tum "$seq/groundtruth.txt" "$run/CameraTrajectory.txt" -a --json > "$run/ape.json" 2>/dev/null ||
    echo '{"rmse": null}' > "$run/ape.json"
}

for preset in $presets; do
  for seed in $seeds; do
    render_tum "$bin" "$out/data/${preset}_s$seed" "$preset" "$seed" "$frames" &
    render_tum "$bin" "$out/data/${preset}_s${seed}_still" "$preset" "$seed" "$frames" --no-movers &
    wait
  done
done
n=0
for preset in $presets; do
  for seed in $seeds; do
    for variant in $variants; do
      mkdir -p "$out/runs"
      one "$preset" "$seed" "$variant" &
      n=$((n + 1))
      if [ "$n" -ge "$jobs" ]; then wait -n; n=$((n - 1)); fi
    done
  done
done
wait

cm() { [ -f "$1" ] || { echo "-"; return; }; sed -E 's/.*"rmse": *([0-9.eE+-]+|null).*/\1/' "$1" | awk '{ if ($1 == "null") print "-"; else printf "%.2f", $1 * 100 }'; }
{
  extra_hdr="" extra_sep=""
  [ -z "$dilations" ] || { extra_hdr=" oracle / no movers, dilations $dilations |"; extra_sep="---:|"; }
  echo "| sequence | off | semantic-flow, embedded | oracle (ground-truth instances) | no movers | embedded / no movers | oracle / no movers |$extra_hdr"
  echo "|---|---:|---:|---:|---:|---:|---:|$extra_sep"
  for preset in $presets; do
    for seed in $seeds; do
      r="$out/runs/${preset}_s${seed}"
      off=$(cm "${r}_off/ape.json"); emb=$(cm "${r}_embedded/ape.json")
      ora=$(cm "${r}_oracle/ape.json"); still=$(cm "${r}_still/ape.json")
      ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (a == "-" || b == "-" || b == 0) print "-"; else printf "%.2f", a / b }'; }
      spread=""
      if [ -n "$dilations" ]; then
        rs=$(for d in $dilations; do ratio "$(cm "${r}_oracle_d$d/ape.json")" "$still"; echo; done | grep -v '^-$' | sort -n)
        spread=" $( [ -n "$rs" ] && echo "$(head -1 <<<"$rs")-$(tail -1 <<<"$rs")" || echo -) |"
      fi
      echo "| $preset s$seed | $off | $emb | $ora | $still | $(ratio "$emb" "$still") | $(ratio "$ora" "$still") |$spread"
    done
  done
} | tee "$out/table.md"
