#!/usr/bin/env bash
# Monocular in dynamic scenes over many seeds (the monocular issue's comparison): synthetic
# walking_xyz, walking_halfsphere and sitting_xyz, each seed also rendered without its
# movers (`synth --no-movers`: the static reference of the same camera path), `off`
# against `semantic-flow` (embedded models), threaded and lockstep (--deterministic),
# through `sfgslam bench` (Sim(3)-aligned keyframe APE). Single monocular runs are chaotic,
# so the summary is the median and the range over the seeds.
#
# Usage: scripts/bench-mono-seeds.sh [OUT]
#   PRESETS, SEEDS (default 300-307, never used while tuning), FRAMES (300), REPEATS (1)
# Writes OUT/results/ (the bench's tables) and OUT/summary.md, and prints the summary:
# per preset, mode and variant the median APE (cm), its range, the median ratio to the
# same seed's static run, the seeds lost (no trajectory) or over 5x the static APE, and
# the median share of frames tracked.
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-bench_mono_seeds}")"
presets="${PRESETS:-walking_xyz walking_halfsphere sitting_xyz}"
seeds="${SEEDS:-300 301 302 303 304 305 306 307}"
frames="${FRAMES:-300}"
repeats="${REPEATS:-1}"
. scripts/lib.sh
bin="$(sfgslam_bin)"
mkdir -p "$out/data"
manifest="$out/bench.toml"
echo 'variants = ["off", "semantic-flow"]' > "$manifest"
for preset in $presets; do
  for seed in $seeds; do
    for kind in moving still; do
      seq="$out/data/${preset}_s${seed}_$kind"
      extra=()
      [ "$kind" = still ] && extra=(--no-movers)
      render_tum "$bin" "$seq" "$preset" "$seed" "$frames" "${extra[@]}"
      tum_entry "$preset $seed $kind threaded" "$seq" mono >> "$manifest"
      tum_entry "$preset $seed $kind lockstep" "$seq" mono '"--deterministic"' >> "$manifest"
    done
  done
done
"$bin" bench "$manifest" --repeats "$repeats" --out "$out/results" >/dev/null

# results.csv: sequence,variant,repeat,status,ape_cm,... (sequence "PRESET SEED KIND MODE").
awk -F, '
  NR == 1 { next }
  {
    gsub(/"/, "")  # quoted names (they hold spaces; no commas)
    split($1, n, " "); key = n[1] " " n[4] " " $2; sk = key " " n[2]
    if (n[3] == "still") { if ($5 != "") still[sk] = $5; next }
    keys[key] = 1
    if ($5 == "") { lost[key]++; next }
    moving[sk] = $5; tracked[sk] = $11
  }
  function med(a, k,   i, j, t) {
    for (i = 2; i <= k; i++) for (j = i; j > 1 && a[j-1] > a[j]; j--) { t = a[j]; a[j] = a[j-1]; a[j-1] = t }
    return k % 2 ? a[(k+1)/2] : (a[k/2] + a[k/2+1]) / 2
  }
  END {
    print "| preset | mode | variant | seeds | median APE (cm) | range | median ratio to static | seeds over 5x | lost | median tracked share |"
    print "|---|---|---|---:|---:|---|---:|---:|---:|---:|"
    for (key in keys) {
      k = 0; r = 0; over = 0; delete v; delete q; delete t
      for (sk in moving) if (index(sk, key " ") == 1) {
        v[++k] = moving[sk]; t[k] = tracked[sk]
        if (still[sk] > 0) { q[++r] = moving[sk] / still[sk]; if (q[r] > 5) over++ }
      }
      split(key, p, " ")
      lo = v[1]; hi = v[1]; for (i = 1; i <= k; i++) { if (v[i] < lo) lo = v[i]; if (v[i] > hi) hi = v[i] }
      if (k == 0) { printf "| %s | %s | %s | 0 | - | - | - | 0 | %d | - |\n", p[1], p[2], p[3], lost[key]; continue }
      printf "| %s | %s | %s | %d | %.2f | %.2f-%.2f | %s | %d | %d | %.2f |\n", p[1], p[2], p[3], k, med(v, k), lo, hi, (r ? sprintf("%.2f", med(q, r)) : "-"), over, lost[key] + 0, med(t, k)
    }
  }' "$out/results/results.csv" | { read -r h1; read -r h2; echo "$h1"; echo "$h2"; sort; } | tee "$out/summary.md"
