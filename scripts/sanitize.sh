#!/usr/bin/env bash
# `make sanitize`: the C++ core built with AddressSanitizer + UndefinedBehaviorSanitizer,
# then with ThreadSanitizer (one target folder for both: switching SFGSLAM_SANITIZE
# rebuilds only the core, see build.rs, not the dependencies), and the binaries run,
# threaded as users run them, on:
#   - a 100-frame RGB-D walking sequence, semantic-flow with the embedded models;
#   - a 100-frame KITTI-like stereo sequence, semantic-flow;
#   - a 100-frame monocular walking sequence, semantic-flow;
#   - the 600-frame `loop` preset, RGB-D, motion removal off: loop closing and global BA run.
# Loop closing is on in every run; the ThreadSanitizer runs have motion removal off (see
# below). Writes OUT/sanitize.md: per sanitizer and run the exit
# code and the number of reports; exits 1 when any run reports or fails.
#
# Usage: scripts/sanitize.sh [OUT]   (SANITIZERS="address thread" picks the builds)
set -euo pipefail
cd "$(dirname "$0")/.."
out="$(realpath -m "${1:-target/sanitize-runs}")"
root="$PWD"
. scripts/lib.sh
mkdir -p "$out/data"
# Reports as the sanitizers print them, leaks included; only TSan has suppressions
# (scripts/tsan.supp: uninstrumented libraries' threads).
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=0"
export TSAN_OPTIONS="halt_on_error=0:second_deadlock_stack=1:suppressions=$root/scripts/tsan.supp"
pattern='ERROR: AddressSanitizer|ERROR: LeakSanitizer|runtime error:|WARNING: ThreadSanitizer'
table="| sanitizer | run | exit | reports | seconds |
|---|---|---:|---:|---:|"
failed=0
target="target/sanitizers"
cargo build --release --bin sfgslam  # renders the sequences (Rust only, no sanitizer)
d="$out/data"
render_tum "$root/target/release/sfgslam" "$d/rgbd" walking_xyz 1 100
render_tum "$root/target/release/sfgslam" "$d/mono" walking_halfsphere 1 100
render_tum "$root/target/release/sfgslam" "$d/loop" loop 0 600
render_kitti "$root/target/release/sfgslam" "$d/stereo" street 1 100
for kind in ${SANITIZERS:-address thread}; do
  SFGSLAM_SANITIZE=$kind CARGO_TARGET_DIR=$target cargo build --profile sanitize --bin sfgslam
  bin="$root/$target/sanitize/sfgslam"
  # The runtime first in the load order (before libc's malloc and OpenCV).
  case $kind in
    address) preload="$(gcc -print-file-name=libasan.so)" ;;
    thread) preload="$(gcc -print-file-name=libtsan.so)" ;;
  esac
  sanitized() { LD_PRELOAD="$preload" "$bin" "$@"; }
  for run in rgbd stereo mono loop; do
    r="$out/$kind/$run"
    mkdir -p "$r"
    case $run in
      rgbd | loop) args=(rgbd --settings "$d/$run/settings.yaml" --sequence "$d/$run"
                         --associations "$d/$run/associations.txt") ;;
      stereo) args=(stereo --settings "$d/stereo/settings.yaml" --sequence "$d/stereo/sequences/00") ;;
      mono) args=(mono --settings "$d/mono/settings.yaml" --sequence "$d/mono") ;;
    esac
    # ThreadSanitizer sees the core's threads (pthread mutexes) but not stable Rust's
    # futex channels that hand frames from the mask thread to tracking: its runs are
    # the threaded core alone.
    if [ $run = loop ] || [ $kind = thread ]; then args+=(--motion-removal off); fi
    start=$(date +%s)
    rc=0
    sanitized run "${args[@]}" --out "$r" >"$r/log.txt" 2>&1 || rc=$?
    seconds=$(($(date +%s) - start))
    reports=$(grep -cE "$pattern" "$r/log.txt" || true)
    table+="
| $kind | $run | $rc | $reports | $seconds |"
    if [ "$rc" != 0 ] || [ "$reports" != 0 ]; then
      failed=1
      grep -E -A12 "$pattern" "$r/log.txt" | head -60 >&2 || tail -20 "$r/log.txt" >&2
    fi
  done
done
echo "$table" | tee "$out/sanitize.md"
exit $failed
