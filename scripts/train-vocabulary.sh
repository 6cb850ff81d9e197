#!/usr/bin/env bash
# Rebuilds the embedded vocabulary third_party/vocabulary/sfgslam_voc_k10_L4.bin:
# the photos of Debian's opencv-doc (Apache-2.0 / BSD-3-Clause) plus every 10th frame
# of two synthetic sequences rendered here (seeds unlike the tests' defaults).
# Deterministic: the same inputs give the same file. Usage: scripts/train-vocabulary.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-third_party/vocabulary/sfgslam_voc_k10_L4.bin}"
data=/usr/share/doc/opencv-doc/examples/data
[ -d "$data" ] || { echo "$data: missing (apt install opencv-doc)" >&2; exit 1; }
cargo build --release --bin sfgslam
bin=target/release/sfgslam
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$bin" synth tum --preset walking_xyz --frames 200 --seed 7 --out "$work/tum" >/dev/null
"$bin" synth kitti --frames 200 --out "$work/kitti" >/dev/null
mapfile -t images < <(
  ls "$data"/*.jpg "$data"/*.png
  ls "$work"/tum/rgb/*.png | awk 'NR % 10 == 1'
  ls "$work"/kitti/sequences/*/image_0/*.png | awk 'NR % 10 == 1'
)
"$bin" vocab train --k 10 --levels 4 --out "$out" "${images[@]}"
