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
cargo build --release --bin sfgslam >/dev/null
bin="$PWD/target/release/sfgslam"
seq="$out/data/${preset}_s${seed}_f$frames"
mkdir -p "$out"
[ -f "$seq/associations.txt" ] ||
  "$bin" synth tum --preset "$preset" --seed "$seed" --frames "$frames" --out "$seq" >/dev/null
extra=""
for a in ${EXTRA:-}; do extra="$extra, \"$a\""; done
cat > "$out/manifest.toml" <<TOML
variants = ["off"]

[[variant]]
name = "semantic-flow"
args = ["--motion-removal", "semantic-flow"$extra]

[[sequence]]
name = "$preset seed $seed ($frames frames)"
format = "tum"
path = "$seq"
settings = "$seq/settings.yaml"
associations = "associations.txt"
groundtruth = "groundtruth.txt"
TOML
"$bin" bench "$out/manifest.toml" --out "$out/runs" --jobs 1 --repeats "$repeats"
cp "$out/runs/table.md" "$out/table.md"
