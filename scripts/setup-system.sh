#!/usr/bin/env bash
# Install the Debian packages ddpmi-console needs, and only those that are missing.
#   rendering : Mesa EGL + OSMesa for MuJoCo's offscreen camera on a CPU-only machine
#   browser   : Debian's Chromium for the Playwright GUI tests (never a browser download)
#   ros       : ROS 1 (rospy, rosmaster, message packages) from Debian for the CRTK bridge, plus
#               PyKDL and the std/geometry .msg files that the official dVRK Python clients need
#               (docs/dvrk.md, "Running the official dVRK scripts")
# Usage: scripts/setup-system.sh [rendering] [browser] [ros]   (no argument: all groups)
set -euo pipefail

declare -A GROUPS_PKGS=(
  [rendering]="libegl1 libegl-mesa0 libgbm1 libgl1-mesa-dri libosmesa6"
  [browser]="chromium fonts-dejavu-core"
  [python]="python3-venv python3-dev"
  [ros]="ros-core python3-rospy python3-rosmaster python3-roslib python3-sensor-msgs python3-geometry-msgs python3-std-msgs python3-genpy python3-pykdl ros-std-msgs ros-geometry-msgs"
)

groups=("$@")
[ ${#groups[@]} -eq 0 ] && groups=(rendering browser ros)

missing=()
for g in "${groups[@]}"; do
  pkgs=${GROUPS_PKGS[$g]:-}
  if [ -z "$pkgs" ]; then echo "setup-system: unknown group '$g' (rendering, browser, ros, python)" >&2; exit 2; fi
  for p in $pkgs; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$p")
    fi
  done
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup-system: all system packages present (${groups[*]})"
  exit 0
fi

echo "setup-system: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
