#!/bin/sh
# Debian packages that `make test` needs: Chromium and its driver for the viewer's browser test.
# Installed with apt-get only when missing; if they cannot be installed (no root, no network),
# the browser test skips with a message saying so and everything else still runs.
set -u
PACKAGES="chromium chromium-driver"
if command -v chromium >/dev/null 2>&1 && command -v chromedriver >/dev/null 2>&1; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "system-deps: apt-get not found; the browser test will be skipped" >&2
    exit 0
fi
SUDO=""
if [ "$(id -u)" != "0" ]; then
    if command -v sudo >/dev/null 2>&1; then SUDO="sudo -n"; else
        echo "system-deps: not root and no sudo; the browser test will be skipped" >&2
        exit 0
    fi
fi
echo "system-deps: installing $PACKAGES with apt-get" >&2
export DEBIAN_FRONTEND=noninteractive
if ! { $SUDO apt-get update -qq && $SUDO apt-get install -y -qq --no-install-recommends $PACKAGES; } >/tmp/modman-apt.log 2>&1; then
    echo "system-deps: apt-get failed (see /tmp/modman-apt.log); the browser test will be skipped" >&2
fi
exit 0
