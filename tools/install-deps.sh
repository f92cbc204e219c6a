#!/usr/bin/env bash
# Installs fingertrack's build and test dependencies from Debian 12's own packages.
# Everything the build needs is found by CMake from these packages; nothing is downloaded
# from anywhere else.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
packages=(
  build-essential cmake ninja-build pkg-config git
  libopencv-dev libeigen3-dev libceres-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libspdlog-dev libfmt-dev
  python3 python3-venv python3-pip
  liblcm-dev liblcm-bin liblcm-java
  libaravis-dev aravis-tools aravis-tools-cli libusb-1.0-0-dev
  libsystemd-dev systemd
  v4l-utils libv4l-dev
  iproute2 util-linux procps
  # fingertrack-view's screenshot test runs a real X window under Xvfb
  xvfb xauth
  # the fuzz targets (libFuzzer) and the ASan+UBSan build of the tests
  clang-14 libclang-rt-14-dev
)
if ! dpkg-query -W -f='${Status}\n' "${packages[@]}" 2>/dev/null | grep -qv 'install ok installed' \
   && [ "$(dpkg-query -W -f='${Status}\n' "${packages[@]}" 2>/dev/null | wc -l)" -eq "${#packages[@]}" ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi
apt-get update -q
apt-get install -y -q --no-install-recommends "${packages[@]}"
