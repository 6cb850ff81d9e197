#!/usr/bin/env bash
# Reliability sweep: every synthetic TUM preset x seeds (RGB-D and monocular) and every
# KITTI preset x seeds (stereo), threaded (the users' mode), motion removal `off` and
# `semantic-flow`, through `sfgslam bench` (parallel, resumable: a rerun skips finished
# runs). Writes OUT/stress.md: per sensor and variant the runs, crashes (killed by a
# signal), other non-zero exits, lost trajectories (fewer poses in the file than frames
# tracked), runs that never initialised (monocular without parallax), lost frames, resets
# (tracking back to "not initialised" after it was ok) and APE outliers (above 3x the
# median of the same preset, sensor and variant, and above 2 cm / 1 m). Exits 1 when a
# run crashed, failed or lost its trajectory.
#
# Usage: scripts/stress.sh [--quick] [--collect] [OUT]
#   full: 8 TUM presets x 10 seeds (150 frames) and 3 KITTI presets x 5 seeds (100 frames),
#         about an hour on 2 cores;
#   --quick: 3 TUM presets and 1 KITTI preset, 1 seed, 60 frames (a few minutes).
#   JOBS (default 2) runs at a time; TUM_SEEDS / KITTI_SEEDS override the seed lists.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
collect=0
while [ $# -gt 0 ]; do
  case $1 in
    --quick) quick=1; shift ;;
    --collect) collect=1; shift ;;
    *) break ;;
  esac
done
out="$(realpath -m "${1:-target/stress}")"
jobs="${JOBS:-2}"
if [ $quick = 1 ]; then
  tum_presets="static walking_xyz walking_varied"; kitti_presets="street"
  tum_seeds="1"; kitti_seeds="1"; tum_frames=60; kitti_frames=60
else
  tum_presets="static sitting_xyz walking_xyz walking_static walking_rpy walking_halfsphere loop walking_varied"
  kitti_presets="street highway static"
  tum_seeds="1 2 3 4 5 6 7 8 9 10"; kitti_seeds="1 2 3 4 5"; tum_frames=150; kitti_frames=100
fi
tum_seeds="${TUM_SEEDS:-$tum_seeds}"; kitti_seeds="${KITTI_SEEDS:-$kitti_seeds}"
. scripts/lib.sh
bin="$(sfgslam_bin)"
mkdir -p "$out/data"
manifest="$out/manifest.toml"
echo 'variants = ["off", "semantic-flow"]' > "$manifest"
# Seed by seed, so that a sweep cut short has covered every preset.
for s in $(printf '%s\n' $tum_seeds $kitti_seeds | sort -nu); do
  for p in $tum_presets; do
    case " $tum_seeds " in *" $s "*) ;; *) continue ;; esac
    seq="$out/data/tum_${p}_s$s"
    render_tum "$bin" "$seq" "$p" "$s" "$tum_frames"
    for sensor in rgbd mono; do tum_entry "tum $p s$s $sensor" "$seq" "$sensor" >> "$manifest"; done
  done
  for p in $kitti_presets; do
    case " $kitti_seeds " in *" $s "*) ;; *) continue ;; esac
    seq="$out/data/kitti_${p}_s$s"
    render_kitti "$bin" "$seq" "$p" "$s" "$kitti_frames"
    kitti_entry "kitti $p s$s stereo" "$seq" >> "$manifest"
  done
done
# --collect: tabulate the runs finished so far (of a sweep still running or cut short).
only=()
[ $collect = 1 ] && only=(--collect-only)
"$bin" bench "$manifest" --out "$out/runs" --jobs "$jobs" --repeats 1 "${only[@]}" >/dev/null || true
python3 - "$out" <<'PY'
import json, os, re, statistics, sys
from collections import defaultdict
out = sys.argv[1]
results = json.load(open(os.path.join(out, "runs", "results.json")))
def sanitize(name):
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)
cols = ["runs", "not run", "crashes", "non-zero exits", "lost trajectories", "never initialised", "lost frames", "resets", "APE outliers"]
table = defaultdict(lambda: dict.fromkeys(cols, 0))
apes = defaultdict(list)
for r in results:
    fam, preset, _seed, sensor = r["sequence"].split()
    ape = r.get("ape_cm") if fam == "tum" else r.get("t_abs_m")
    if ape is not None:
        apes[(fam, preset, sensor, r["variant"])].append(ape)
outliers = []
for r in results:
    fam, preset, _seed, sensor = r["sequence"].split()
    t = table[(fam, sensor, r["variant"])]
    run = os.path.join(out, "runs", "runs", sanitize(r["sequence"]), sanitize(r["variant"]), str(r["repeat"]))
    if not os.path.exists(os.path.join(run, "run.json")):
        t["not run"] += 1  # the bench writes run.json for every run it started
        continue
    t["runs"] += 1
    rec = json.load(open(os.path.join(run, "run.json")))
    if rec["exit_code"] is None:
        t["crashes"] += 1  # killed by a signal (or never finished)
    elif rec["exit_code"] != 0:
        t["non-zero exits"] += 1
    stats = os.path.join(run, "stats.json")
    states = [f.get("state", "") for f in json.load(open(stats)).get("frames", [])] if os.path.exists(stats) else []
    tracked = sum(s == "ok" for s in states)
    def poses(name):
        path = os.path.join(run, name)
        if not os.path.exists(path):
            return 0
        return sum(1 for l in open(path) if l.strip() and not l.startswith("#"))
    if tracked == 0:
        # Monocular without parallax (pure rotation, a still camera) never initialises,
        # as in ORB-SLAM2: an empty trajectory, not a lost one.
        t["never initialised"] += 1
    elif poses("CameraTrajectory.txt") < tracked or poses("KeyFrameTrajectory.txt") == 0:
        # Every tracked frame has its pose in the file, also across resets.
        t["lost trajectories"] += 1
    if states:
        t["lost frames"] += sum(s == "lost" for s in states)
        seen_ok = False
        for s in states:
            if s == "ok":
                seen_ok = True
            elif seen_ok and s in ("not_initialized", "no_images_yet"):
                t["resets"] += 1
                seen_ok = False
    ape = r.get("ape_cm") if fam == "tum" else r.get("t_abs_m")
    same = apes[(fam, preset, sensor, r["variant"])]
    floor = 1.0 if fam == "kitti" else 2.0  # m for KITTI's t_abs, cm for TUM's APE
    if ape is not None and len(same) > 2 and ape > 3 * statistics.median(same) and ape > floor:
        t["APE outliers"] += 1
        outliers.append(f"{r['sequence']} {r['variant']}: {ape:.3f} (median {statistics.median(same):.3f})")
lines = ["| family | sensor | variant | " + " | ".join(cols) + " |",
         "|---|---|---|" + "---:|" * len(cols)]
for key in sorted(table):
    lines.append(f"| {key[0]} | {key[1]} | {key[2]} | " + " | ".join(str(table[key][c]) for c in cols) + " |")
text = "\n".join(lines) + "\n"
if outliers:
    text += "\nAPE outliers (TUM: APE cm; KITTI: t_abs m):\n" + "\n".join(f"- {o}" for o in outliers) + "\n"
open(os.path.join(out, "stress.md"), "w").write(text)
print(text)
# Crashes, failed runs and lost trajectories fail the sweep (and CI's quick one).
sys.exit(int(any(t["crashes"] or t["non-zero exits"] or t["lost trajectories"] for t in table.values())))
PY
