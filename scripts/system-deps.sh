#!/bin/sh
# Debian packages that `make test` needs, installed with apt-get only when missing:
# - chromium and chromium-driver for the viewer's browser test;
# - Mesa's EGL (libegl1, libegl-mesa0, libgl1-mesa-dri, libgbm1) for MuJoCo's offscreen
#   rendering on the CPU (MUJOCO_GL=egl), which the wrist camera of pick-and-place uses.
# If they cannot be installed (no root, no network), this says so: the browser test then skips;
# the camera's tests need the EGL libraries.
set -u
PACKAGES=""
if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1; then
    PACKAGES="chromium chromium-driver"
fi
if command -v dpkg-query >/dev/null 2>&1; then
    for p in libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1; do
        if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed"; then
            PACKAGES="$PACKAGES $p"
        fi
    done
fi
[ -z "$PACKAGES" ] && exit 0
if ! command -v apt-get >/dev/null 2>&1; then
    echo "system-deps: apt-get not found; tests needing$PACKAGES cannot run" >&2
    exit 0
fi
SUDO=""
if [ "$(id -u)" != "0" ]; then
    if command -v sudo >/dev/null 2>&1; then SUDO="sudo -n"; else
        echo "system-deps: not root and no sudo; tests needing$PACKAGES cannot run" >&2
        exit 0
    fi
fi
echo "system-deps: installing$PACKAGES with apt-get" >&2
export DEBIAN_FRONTEND=noninteractive
# shellcheck disable=SC2086  # the package list is meant to split
if ! { $SUDO apt-get update -qq && $SUDO apt-get install -y -qq --no-install-recommends $PACKAGES; } >/tmp/modman-apt.log 2>&1; then
    echo "system-deps: apt-get failed (see /tmp/modman-apt.log); tests needing them cannot run" >&2
fi
exit 0
