#!/usr/bin/env bash
# Every test of rotorsync, installing what the tests need: the README's test
# command, and what .ci/run calls. Each later part (Python, browser) adds its
# own section below, after the Rust suite.
set -euo pipefail
cd "$(dirname "$0")/.."

# The Rust workspace (unit, integration and doc tests; release profile).
cargo test --workspace --release

# The Python package (crates/rotorsync-py, outside the Cargo workspace):
# a virtual environment in target/py-venv with the pinned requirements, the
# package built and installed from the repository with the one documented
# command (pip install ./crates/rotorsync-py, maturin as its build
# backend), then pytest. The tests compare with the CLI binary.
cargo build --release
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
