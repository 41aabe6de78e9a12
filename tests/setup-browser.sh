#!/usr/bin/env bash
# Installs Debian's Chromium for the viewer's browser test (tests/tests/viewer.rs), if it is missing
# (tests/apt-install.sh: idempotent, sudo when not root, calls at once take turns).
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
    exit 0
fi
"$(dirname "$0")/apt-install.sh" chromium
test -x /usr/bin/chromium
