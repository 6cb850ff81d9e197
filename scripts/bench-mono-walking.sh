#!/usr/bin/env bash
# The monocular walking_xyz comparison of the README and issue 9's note: synthetic
# walking_xyz seeds 0-3 (300 frames), monocular, `off` against `semantic-flow`, lockstep
# (--deterministic, so one repeat is exact), Sim(3)-aligned keyframe ATE.
# Usage: scripts/bench-mono-walking.sh [OUT] (default: bench_mono_walking/)
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-bench_mono_walking}")"
. scripts/lib.sh
bin="$(sfgslam_bin)"
mkdir -p "$out/data"
manifest="$out/bench.toml"
echo 'variants = ["off", "semantic-flow"]' > "$manifest"
for seed in 0 1 2 3; do
  seq="$out/data/walking_xyz_s$seed"
  render_tum "$bin" "$seq" walking_xyz "$seed" 300
  tum_entry "walking_xyz seed $seed" "$seq" mono '"--deterministic"' >> "$manifest"
done
"$bin" bench "$manifest" --repeats 1 --out "$out/results"
