#!/usr/bin/env bash
# Every test of rotorsync, installing what the tests need: the README's test
# command, and what .ci/run calls: Chromium for the browser tests, the Rust
# suite, the Python package and pytest, the lint of the replay page.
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
# It also builds target/release/rotorsync (the CLI's integration tests run
# it), the binary the Python tests and .ci/run's smoke test call: no
# separate `cargo build --release` here, which would build the library and
# the CLI a second time (a build without the dev-dependencies resolves some
# dependencies' features differently).
cargo test --workspace --release

# The Python package (crates/rotorsync-py, outside the Cargo workspace):
# a virtual environment in target/py-venv with the pinned requirements, the
# package built and installed from the repository with the one documented
# command (pip install ./crates/rotorsync-py, maturin as its build
# backend), then pytest. The tests compare with the CLI binary.
venv=target/py-venv
python=${PYTHON:-python3}
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
  -r crates/rotorsync-py/requirements.txt
# The extension's Rust build shares target/ (the library is built once).
PATH="$PWD/$venv/bin:$PATH" CARGO_TARGET_DIR="$PWD/target" "$venv/bin/python" -m pip install --quiet \
  --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps \
  ./crates/rotorsync-py
"$venv/bin/python" -m pytest -q crates/rotorsync-py/tests
# The replay page's own JavaScript, linted with ESLint (pinned by
# crates/rotorsync-cli/assets/viewer/package-lock.json).
viewer=crates/rotorsync-cli/assets/viewer
npm ci --prefix "$viewer" --no-audit --no-fund --loglevel=error
npm run --prefix "$viewer" --silent lint
