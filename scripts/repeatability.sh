#!/usr/bin/env bash
# Threaded repeatability: one RGB-D walking sequence and one stereo street sequence, each
# run REPEATS times (default 10) threaded as users run them, `off` and `semantic-flow`,
# one run at a time (through `sfgslam bench`). Prints per sequence and variant the
# spread of the error over the repeats: min, median, max and max/min (RGB-D: APE cm;
# stereo: KITTI t_abs cm). Writes OUT/repeatability.md.
#
# Usage: scripts/repeatability.sh [OUT [--collect]]   (REPEATS, JOBS=1, SEED=402 override;
#   --collect tabulates the runs finished so far)
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-target/repeatability}")"
repeats="${REPEATS:-10}"
seed="${SEED:-402}"
. scripts/lib.sh
bin="$(sfgslam_bin)"
mkdir -p "$out/data"
render_tum "$bin" "$out/data/walking_xyz" walking_xyz "$seed" 300
render_kitti "$bin" "$out/data/street" street "$seed" 200
manifest="$out/manifest.toml"
{
  echo 'variants = ["off", "semantic-flow"]'
  kitti_entry "street s$seed stereo" "$out/data/street"
  tum_entry "walking_xyz s$seed rgbd" "$out/data/walking_xyz"
} > "$manifest"
# --collect: tabulate the runs finished so far.
only=()
[ "${2:-}" = --collect ] && only=(--collect-only)
"$bin" bench "$manifest" --out "$out/runs" --jobs "${JOBS:-1}" --repeats "$repeats" "${only[@]}" >/dev/null || true
python3 - "$out" <<'PY'
import json, os, re, statistics, sys
from collections import defaultdict
out = sys.argv[1]
errors = defaultdict(list)
failed = defaultdict(int)
for r in json.load(open(os.path.join(out, "runs", "results.json"))):
    run = os.path.join(out, "runs", "runs", re.sub(r"[^A-Za-z0-9._-]", "_", r["sequence"]),
                       re.sub(r"[^A-Za-z0-9._-]", "_", r["variant"]), str(r["repeat"]))
    if not os.path.exists(os.path.join(run, "run.json")):
        continue  # not run (yet)
    e = r.get("ape_cm")
    if e is None and r.get("t_abs_m") is not None:
        e = r["t_abs_m"] * 100
    if e is None:
        failed[(r["sequence"], r["variant"])] += 1
    else:
        errors[(r["sequence"], r["variant"])].append(e)
lines = ["| sequence | variant | runs | min (cm) | median (cm) | max (cm) | max / min | failed |",
         "|---|---|---:|---:|---:|---:|---:|---:|"]
for key in sorted(set(errors) | set(failed)):
    e = sorted(errors[key])
    if e:
        lines.append(f"| {key[0]} | {key[1]} | {len(e)} | {e[0]:.2f} | {statistics.median(e):.2f} | "
                     f"{e[-1]:.2f} | {e[-1] / e[0]:.2f} | {failed[key]} |")
    else:
        lines.append(f"| {key[0]} | {key[1]} | 0 | - | - | - | - | {failed[key]} |")
text = "\n".join(lines) + "\n"
open(os.path.join(out, "repeatability.md"), "w").write(text)
print(text)
PY
