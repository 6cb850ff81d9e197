#!/usr/bin/env bash
# The cost of motion removal, side by side with its accuracy: `off` (the ORB-SLAM2
# baseline) against `semantic-flow` with the embedded models on a synthetic walking room,
# through `sfgslam bench` (APE, RPE, wall time per frame, median tracking time; median
# over repeats). One run at a time: timings of runs that share 2 cores mean nothing.
#
# Usage: scripts/bench-cost.sh [OUT]
#   PRESET=walking_xyz SEED=301 FRAMES=300 REPEATS=3 EXTRA="" (defaults below; EXTRA:
#   more flags for the semantic-flow runs, e.g. "--segment-every 1")
# Writes OUT/table.md, OUT/results.csv and prints the table.
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-target/bench-cost}")"
preset="${PRESET:-walking_xyz}"
seed="${SEED:-301}"
frames="${FRAMES:-300}"
repeats="${REPEATS:-3}"
. scripts/lib.sh
bin="$(sfgslam_bin)"
seq="$out/data/${preset}_s${seed}_f$frames"
mkdir -p "$out"
render_tum "$bin" "$seq" "$preset" "$seed" "$frames"
extra=""
for a in ${EXTRA:-}; do extra="$extra, \"$a\""; done
cat > "$out/manifest.toml" <<TOML
variants = ["off"]

[[variant]]
name = "semantic-flow"
args = ["--motion-removal", "semantic-flow"$extra]
TOML
tum_entry "$preset seed $seed ($frames frames)" "$seq" >> "$out/manifest.toml"
"$bin" bench "$out/manifest.toml" --out "$out/runs" --jobs 1 --repeats "$repeats"
cp "$out/runs/table.md" "$out/table.md"
