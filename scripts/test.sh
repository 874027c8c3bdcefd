#!/usr/bin/env bash
# Every test of rotorsync, installing what the tests need: the README's test
# command, and what .ci/run calls. Each later part (Python, browser) adds its
# own section below, after the Rust suite.
set -euo pipefail
cd "$(dirname "$0")/.."

# The browser tests of `rotorsync view` (crates/rotorsync-cli/tests/
# view_browser.rs, part of the Rust suite) drive headless Chromium: Debian's
# `chromium`, installed here when missing (or ROTORSYNC_CHROMIUM names one).
# Without it they fail, they do not skip.
if [ -z "${ROTORSYNC_CHROMIUM:-}" ] && ! command -v chromium > /dev/null 2>&1; then
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  echo "installing chromium (apt-get) for the browser tests"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium > /dev/null
fi

# The Rust workspace (unit, integration and doc tests; release profile).
cargo test --workspace --release

# The replay page's own JavaScript, linted with ESLint (pinned by
# crates/rotorsync-cli/assets/viewer/package-lock.json).
viewer=crates/rotorsync-cli/assets/viewer
npm ci --prefix "$viewer" --no-audit --no-fund --loglevel=error
npm run --prefix "$viewer" --silent lint
