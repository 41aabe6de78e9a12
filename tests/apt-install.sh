#!/usr/bin/env bash
# Installs the Debian packages named as arguments, those of them not installed yet, for the tests
# that need them (the viewer's browser test, the emulated AVX-512 kernel tests, the Slurm test).
# Idempotent; uses sudo when not run as root. Calls at once take turns on a lock: a later one finds
# them installed.
#   tests/apt-install.sh [--no-install-recommends] PACKAGE...
set -euo pipefail
options=()
if [ "${1:-}" = --no-install-recommends ]; then
    options=("$1")
    shift
fi
missing() {
    local package
    for package in "$@"; do
        dpkg-query -W -f='${Status}\n' "$package" 2>/dev/null | grep -q '^install ok installed$' \
            || echo "$package"
    done
}
[ -n "$(missing "$@")" ] || exit 0
exec 9>"${TMPDIR:-/tmp}/intentions-apt-install.lock"
flock -w 900 9
mapfile -t wanted < <(missing "$@")
[ "${#wanted[@]}" -gt 0 ] || exit 0
if [ "$(id -u)" -eq 0 ]; then
    sudo=()
elif command -v sudo >/dev/null; then
    sudo=(sudo -n)
else
    echo "apt-install.sh: not root and no sudo: install Debian's ${wanted[*]} by hand" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
# (and wait for an apt that something else runs)
"${sudo[@]}" apt-get -o DPkg::Lock::Timeout=600 update -q
"${sudo[@]}" apt-get -o DPkg::Lock::Timeout=600 install -y -q "${options[@]}" "${wanted[@]}"
