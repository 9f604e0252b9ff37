#!/bin/sh
# Installs the headless Chromium the browser tests (tests/html_report.rs) drive.
# Idempotent: does nothing when a suitable browser is already on PATH.
# Debian/Ubuntu only (apt); needs root (or sudo). Software WebGL comes from SwiftShader,
# which the Debian package bundles, so no GPU is needed.
set -eu
for b in chromium-headless-shell chromium chromium-browser; do
  if command -v "$b" >/dev/null 2>&1; then
    echo "browser already installed: $(command -v "$b")"
    exit 0
  fi
done
SUDO=""
if [ "$(id -u)" != "0" ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# chromium-headless-shell is the smaller package (no X11 UI); fall back to full chromium.
$SUDO apt-get install -y --no-install-recommends chromium-headless-shell \
  || $SUDO apt-get install -y --no-install-recommends chromium
for b in chromium-headless-shell chromium chromium-browser; do
  if command -v "$b" >/dev/null 2>&1; then
    echo "installed: $(command -v "$b")"
    exit 0
  fi
done
echo "install.sh: no chromium binary found after apt-get install" >&2
exit 1
