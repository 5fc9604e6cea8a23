#!/usr/bin/env bash
# Installs blort's build and test dependencies from Debian 12 packages; does nothing when they
# are already present (idempotent). Needs root or sudo for the install step only.
set -euo pipefail
packages=(
  build-essential cmake pkg-config
  libopencv-dev libopencv-contrib-dev libeigen3-dev libglm-dev libassimp-dev libtinygltf-dev
  libegl-dev libegl-mesa0 libgl-dev libgl1-mesa-dri libosmesa6-dev libomp-dev libgtest-dev
  libvisp-dev visp-images-data
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "blort: installing ${missing[*]}" >&2
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
