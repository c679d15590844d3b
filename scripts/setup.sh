#!/usr/bin/env bash
# Installs every Debian package flyvo needs to build, test and benchmark on the host.
# Idempotent: when everything is already installed it does nothing but check.
set -euo pipefail

packages=(
  cmake ninja-build pkg-config g++ make git file
  libeigen3-dev
  # The loop closer's pose graph.
  libceres-dev
  # The onboard binary's configuration file (line/column marks in its errors).
  libyaml-cpp-dev
  # Only the OpenCV -dev parts flyvo links; the full libopencv-dev drags in VTK and Qt.
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev
  libopencv-calib3d-dev libopencv-features2d-dev libopencv-video-dev libopencv-flann-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  # pkg-config aravis-0.8 names libusb-1.0 but libaravis-dev does not depend on it.
  libaravis-dev libusb-1.0-0-dev aravis-tools aravis-tools-cli
  iproute2 util-linux valgrind
  # CI's source checks: the layering (scripts/check-layers.py), the format (.clang-format) and
  # the file and function sizes (scripts/check-sizes.py, which finds functions with ctags).
  python3 clang-format universal-ctags
  # The fuzz harnesses (tests/fuzz, preset "fuzz"): clang and its runtimes (libFuzzer, ASan,
  # UBSan); `time` for the sanitizer stage's CPU seconds (scripts/test-sanitizers.sh).
  clang-14 libclang-rt-14-dev time
)
# The MAVLink test decodes with an npm package; Node may come from elsewhere than Debian.
command -v node >/dev/null 2>&1 || packages+=(nodejs)
command -v npm >/dev/null 2>&1 || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#packages[@]} packages present"
else
  echo "setup: installing ${missing[*]}"
  sudo_cmd=()
  [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The independent MAVLink decoder used by the output tests (pinned by its package-lock.json).
bash "$(dirname "$0")/../tests/output/mavlink_decoder/install.sh"
