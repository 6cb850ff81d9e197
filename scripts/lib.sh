# Shared by the scripts that render synthetic sequences and run them through
# `sfgslam bench`: source it after `cd` to the repository root.

# Builds the release binary and prints its path; SFGSLAM_BIN names another binary (an
# installed one, or a copy that a rebuild during a long sweep does not replace).
sfgslam_bin() {
  if [ -n "${SFGSLAM_BIN:-}" ]; then
    realpath "$SFGSLAM_BIN"
    return
  fi
  cargo build --release --bin sfgslam >/dev/null
  echo "$PWD/target/release/sfgslam"
}

# render_tum BIN DIR PRESET SEED FRAMES [FLAG...]: renders a TUM-layout sequence once
# (a rerun keeps it).
render_tum() {
  local bin=$1 dir=$2 preset=$3 seed=$4 frames=$5
  shift 5
  [ -f "$dir/associations.txt" ] ||
    "$bin" synth tum --preset "$preset" --seed "$seed" --frames "$frames" "$@" --out "$dir" >/dev/null
}

# render_kitti BIN DIR PRESET SEED FRAMES: the same for a KITTI-layout sequence.
render_kitti() {
  local bin=$1 dir=$2 preset=$3 seed=$4 frames=$5
  [ -f "$dir/sequences/00/times.txt" ] ||
    "$bin" synth kitti --preset "$preset" --seed "$seed" --frames "$frames" --out "$dir" >/dev/null
}

# tum_entry NAME DIR [SENSOR [ARGS]]: a bench manifest's [[sequence]] for a rendered TUM
# sequence (SENSOR rgbd by default; ARGS a TOML list body, e.g. '"--deterministic"').
tum_entry() {
  local name=$1 dir=$2 sensor=${3:-rgbd} args=${4:-}
  printf '\n[[sequence]]\nname = "%s"\nformat = "tum"\nsensor = "%s"\npath = "%s"\n' \
    "$name" "$sensor" "$dir"
  printf 'settings = "%s/settings.yaml"\ngroundtruth = "groundtruth.txt"\n' "$dir"
  [ "$sensor" = mono ] || printf 'associations = "associations.txt"\n'
  [ -z "$args" ] || printf 'args = [%s]\n' "$args"
}

# kitti_entry NAME DIR: the same for a rendered KITTI sequence (stereo).
kitti_entry() {
  local name=$1 dir=$2
  printf '\n[[sequence]]\nname = "%s"\nformat = "kitti"\npath = "%s/sequences/00"\n' "$name" "$dir"
  printf 'settings = "%s/settings.yaml"\ngroundtruth = "%s/poses/00.txt"\n' "$dir" "$dir"
}
