#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian 12 machine: installs the apt packages the C++
# core and the tests need, and puts ONNX Runtime's shared library (from the PyPI wheel
# `onnxruntime`) into third_party/onnxruntime/. Does nothing when all is in place.
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
ORT_VERSION="1.32.0"
ORT_DIR="$root/third_party/onnxruntime"
ORT_LIB="$ORT_DIR/libonnxruntime.so.$ORT_VERSION"
APT_PACKAGES=(libopencv-dev libeigen3-dev libceres-dev clang libclang-dev pkg-config fonts-dejavu-core
              opencv-doc python3 python3-pip python3-venv)

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"
  elif command -v sudo >/dev/null 2>&1; then sudo "$@"
  else echo "setup: need root or sudo to run: $*" >&2; exit 1
  fi
}

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo not found: install Rust (https://rustup.rs) and re-run" >&2
  exit 1
fi

if [ ! -f "$ORT_LIB" ]; then
  echo "setup: fetching ONNX Runtime $ORT_VERSION from the PyPI wheel"
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' EXIT
  # The shared library is the same in every CPython build of the wheel: pin one.
  python3 -m pip download --quiet --no-deps --only-binary=:all: \
    --platform manylinux_2_28_x86_64 --python-version 3.11 \
    -d "$tmp" "onnxruntime==$ORT_VERSION"
  mkdir -p "$ORT_DIR"
  python3 - "$tmp"/onnxruntime-*.whl "$ORT_DIR" <<'PY'
import sys, zipfile, os
wheel, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z:
    for name in z.namelist():
        base = os.path.basename(name)
        if name.startswith("onnxruntime/capi/") and base.startswith("libonnxruntime.so"):
            with z.open(name) as src, open(os.path.join(out, base), "wb") as dst:
                dst.write(src.read())
            print("setup: extracted", base)
PY
fi
[ -f "$ORT_LIB" ] || { echo "setup: $ORT_LIB missing after extraction" >&2; exit 1; }
