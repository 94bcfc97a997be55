#!/usr/bin/env bash
# Set up everything cpsnav needs on a fresh machine, from this repository's own files.
#   bash tools/bootstrap.sh            -> .venv with cpsnav and its test/plot extras
# As root (CI, a lab machine you administer) it also installs the optional Debian packages
# used by the hardware-free Kinect/OpenNI2 test paths (libfreenect-dev, libopenni2-0).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && [ "${CPSNAV_NO_APT:-0}" != 1 ]; then
    need=""
    for p in libfreenect-dev libopenni2-0; do
        dpkg -s "$p" >/dev/null 2>&1 || need="$need $p"
    done
    if [ -n "$need" ]; then
        (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $need >/dev/null) \
            || echo "bootstrap: could not install$need (optional; those tests will skip)" >&2
    fi
fi
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e ".[test,plot,openni]"
