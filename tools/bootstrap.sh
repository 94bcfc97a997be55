#!/usr/bin/env bash
# Set up everything cpsnav needs on a fresh machine, from this repository's own files.
#   bash tools/bootstrap.sh            -> .venv with cpsnav and its test/plot/openni/sweep/live extras
# As root (CI, a lab machine you administer) it also installs the optional Debian packages
# used by the hardware-free Kinect/OpenNI2 test paths (libfreenect-dev, libopenni2-0) and
# Debian's ROS 1 (ros-core, rospy, rosbag and the message packages; ~1.5 min) for
# `cpsnav ros` and the bag reference-reader tests.
#   CPSNAV_NO_APT=1   skip apt entirely         CPSNAV_NO_ROS=1   skip only the ROS packages
# ROS 1 on Debian is system Python (/usr/lib/python3/dist-packages). When that Python has the
# venv's major.minor version and rospy is installed, the venv gets a .pth file appending that
# directory to its sys.path, after the venv's own site-packages: the venv's packages always win,
# and Debian's only fill in what the venv lacks (rospy, rosbag, genpy, the messages...).
set -euo pipefail
cd "$(dirname "$0")/.."
ROS_DEBS="ros-core python3-rospy python3-rosbag python3-rostopic python3-rosservice \
python3-std-msgs python3-std-srvs python3-geometry-msgs python3-nav-msgs python3-sensor-msgs \
python3-tf2-msgs"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && [ "${CPSNAV_NO_APT:-0}" != 1 ]; then
    need=""
    want="libfreenect-dev libopenni2-0"
    [ "${CPSNAV_NO_ROS:-0}" = 1 ] || want="$want $ROS_DEBS"
    for p in $want; do
        dpkg -s "$p" >/dev/null 2>&1 || need="$need $p"
    done
    if [ -n "$need" ]; then
        (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
            --no-install-recommends $need >/dev/null) \
            || echo "bootstrap: could not install$need (optional; those tests will skip)" >&2
    fi
fi
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e ".[test,plot,openni,sweep,live]"
# Debian's ROS 1 Python packages, seen from the venv (see above)
ROS_DIST=/usr/lib/python3/dist-packages
PTH=$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/cpsnav-debian-ros.pth
rm -f "$PTH"
if [ "${CPSNAV_NO_ROS:-0}" != 1 ] && [ -d "$ROS_DIST/rospy" ] && [ -x /usr/bin/python3 ]; then
    sysver=$(/usr/bin/python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])')
    venvver=$(.venv/bin/python -c 'import sys; print("%d.%d" % sys.version_info[:2])')
    if [ "$sysver" = "$venvver" ]; then
        echo "$ROS_DIST" > "$PTH"
    else
        echo "bootstrap: Debian's ROS packages are for Python $sysver, the venv is $venvver;" \
             "cpsnav ros and the ROS tests will skip (make the venv with PYTHON=/usr/bin/python3)" >&2
    fi
fi
