#!/usr/bin/env bash
# The monocular walking_xyz comparison of the README and issue 9's note: synthetic
# walking_xyz seeds 0-3 (300 frames), monocular, `off` against `semantic-flow`, lockstep
# (--deterministic, so one repeat is exact), Sim(3)-aligned keyframe ATE.
# Usage: scripts/bench-mono-walking.sh [OUT] (default: bench_mono_walking/)
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-bench_mono_walking}")"
cargo build --release --bin sfgslam
bin=target/release/sfgslam
mkdir -p "$out/data"
manifest="$out/bench.toml"
echo 'variants = ["off", "semantic-flow"]' > "$manifest"
for seed in 0 1 2 3; do
  seq="$out/data/walking_xyz_s$seed"
  [ -f "$seq/rgb.txt" ] || "$bin" synth tum --preset walking_xyz --seed "$seed" --out "$seq" >/dev/null
  cat >> "$manifest" <<TOML

[[sequence]]
name = "walking_xyz seed $seed"
format = "tum"
sensor = "mono"
path = "$seq"
settings = "$seq/settings.yaml"
groundtruth = "groundtruth.txt"
args = ["--deterministic"]
TOML
done
"$bin" bench "$manifest" --repeats 1 --out "$out/results"
