#!/usr/bin/env bash
# Installs Debian's Chromium for the viewer's browser test (tests/tests/viewer.rs), if it is missing.
# Idempotent: does nothing when /usr/bin/chromium exists. Uses sudo when not run as root. Two calls
# at once (the browser tests run in parallel) take turns: the second waits and finds it installed.
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
    exit 0
fi
exec 9>"${TMPDIR:-/tmp}/intentions-setup-browser.lock"
flock -w 900 9
if [ -x /usr/bin/chromium ]; then
    exit 0
fi
if [ "$(id -u)" -eq 0 ]; then
    sudo=()
elif command -v sudo >/dev/null; then
    sudo=(sudo -n)
else
    echo "setup-browser.sh: not root and no sudo: install Debian's chromium package by hand" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
# (and wait for an apt that something else runs)
"${sudo[@]}" apt-get -o DPkg::Lock::Timeout=600 update -q
"${sudo[@]}" apt-get -o DPkg::Lock::Timeout=600 install -y -q chromium
test -x /usr/bin/chromium
