#!/usr/bin/env bash
# Monocular in dynamic scenes over many seeds (the monocular issue's comparison): synthetic
# walking_xyz, walking_halfsphere and sitting_xyz, `off` against `semantic-flow` (embedded
# models), threaded and lockstep (--deterministic), through `sfgslam bench` (Sim(3)-aligned
# keyframe APE). Each seed is also rendered without its movers (`synth --no-movers`) and
# run once, `off` and lockstep: the static APE of the same camera path, which every
# variant's ratio on that seed is taken against. Single monocular runs are chaotic, so the
# summary is the median and the range over the seeds.
#
# Usage: scripts/bench-mono-seeds.sh [OUT]
#   PRESETS, SEEDS (default 300-307, never used while tuning), FRAMES (300), REPEATS (1),
#   VARIANTS ("off semantic-flow"), MODES ("threaded lockstep")
# Writes OUT/results/{moving,still}/ (the bench's tables) and OUT/summary.md, and prints
# the summary: per preset, mode and variant the median APE (cm), its range, the median
# ratio to the same seed's static run, the seeds lost (no trajectory) or over 5x the static
# APE, and the median share of frames tracked.
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-bench_mono_seeds}")"
presets="${PRESETS:-walking_xyz walking_halfsphere sitting_xyz}"
seeds="${SEEDS:-300 301 302 303 304 305 306 307}"
frames="${FRAMES:-300}"
repeats="${REPEATS:-1}"
variants="${VARIANTS:-off semantic-flow}"
modes="${MODES:-threaded lockstep}"
. scripts/lib.sh
bin="$(sfgslam_bin)"
mkdir -p "$out/data"
moving="$out/moving.toml"
still="$out/still.toml"
printf 'variants = [%s]\n' "$(printf '"%s", ' $variants | sed 's/, $//')" > "$moving"
echo 'variants = ["off"]' > "$still"
for preset in $presets; do
  for seed in $seeds; do
    seq="$out/data/${preset}_s${seed}_moving"
    render_tum "$bin" "$seq" "$preset" "$seed" "$frames"
    for mode in $modes; do
      args=''
      [ "$mode" = lockstep ] && args='"--deterministic"'
      tum_entry "$preset $seed moving $mode" "$seq" mono "$args" >> "$moving"
    done
    seq="$out/data/${preset}_s${seed}_still"
    render_tum "$bin" "$seq" "$preset" "$seed" "$frames" --no-movers
    tum_entry "$preset $seed still lockstep" "$seq" mono '"--deterministic"' >> "$still"
  done
done
for kind in still moving; do
  "$bin" bench "$out/$kind.toml" --repeats "$repeats" --out "$out/results/$kind" >/dev/null
done

# results.csv: sequence,variant,repeat,status,ape_cm,... (sequence "PRESET SEED KIND MODE").
awk -F, '
  FNR == 1 { next }
  {
    gsub(/"/, "")  # quoted names (they hold spaces; no commas)
    split($1, n, " ")
    if (n[3] == "still") { if ($5 != "") still[n[1] " " n[2]] = $5; next }
    key = n[1] " " n[4] " " $2; sk = key " " n[2]
    keys[key] = 1; seed[sk] = n[1] " " n[2]
    if ($5 == "") { lost[key]++; next }
    moving[sk] = $5; tracked[sk] = $11
  }
  function med(a, k,   i, j, t) {
    for (i = 2; i <= k; i++) for (j = i; j > 1 && a[j-1] > a[j]; j--) { t = a[j]; a[j] = a[j-1]; a[j-1] = t }
    return k % 2 ? a[(k+1)/2] : (a[k/2] + a[k/2+1]) / 2
  }
  END {
    print "| preset | mode | variant | seeds | median APE (cm) | range | median ratio to static | ratios | seeds over 5x | lost | median tracked share |"
    print "|---|---|---|---:|---:|---|---:|---|---:|---:|---:|"
    for (key in keys) {
      k = 0; r = 0; over = 0; lo = ""; hi = ""; delete v; delete q; delete t
      for (sk in moving) if (index(sk, key " ") == 1) {
        v[++k] = moving[sk]; t[k] = tracked[sk]
        s = still[seed[sk]]
        if (s > 0) { q[++r] = moving[sk] / s; if (q[r] > 5) over++ }
      }
      split(key, p, " ")
      if (k == 0) { printf "| %s | %s | %s | 0 | - | - | - | - | 0 | %d | - |\n", p[1], p[2], p[3], lost[key]; continue }
      lo = v[1]; hi = v[1]; for (i = 1; i <= k; i++) { if (v[i] < lo) lo = v[i]; if (v[i] > hi) hi = v[i] }
      qlo = q[1]; qhi = q[1]; for (i = 1; i <= r; i++) { if (q[i] < qlo) qlo = q[i]; if (q[i] > qhi) qhi = q[i] }
      printf "| %s | %s | %s | %d | %.2f | %.2f-%.2f | %s | %s | %d | %d | %.2f |\n", p[1], p[2], p[3], k, med(v, k), lo, hi, (r ? sprintf("%.2f", med(q, r)) : "-"), (r ? sprintf("%.2f-%.2f", qlo, qhi) : "-"), over, lost[key] + 0, med(t, k)
    }
  }' "$out/results/still/results.csv" "$out/results/moving/results.csv" |
  { read -r h1; read -r h2; echo "$h1"; echo "$h2"; sort; } | tee "$out/summary.md"
