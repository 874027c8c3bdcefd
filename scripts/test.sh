#!/usr/bin/env bash
# Every test of rotorsync, installing what the tests need: the README's test
# command, and what .ci/run calls. Each later part (Python, browser) adds its
# own section below, after the Rust suite.
set -euo pipefail
cd "$(dirname "$0")/.."

# The Rust workspace (unit, integration and doc tests; release profile).
cargo test --workspace --release
