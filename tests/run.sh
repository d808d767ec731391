#!/usr/bin/env bash
# All the tests: Rust unit and integration tests, then the end-to-end checks with real clients
# (fmpy, rerun-sdk, pythonfmu) against the packaged FMUs and the runner.
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== Python clients (pinned, in .venv)"
bash tests/setup_venv.sh
echo "== build and package the FMUs"
cargo build --workspace --bins --tests
cargo run --quiet -p fmu --bin package-fmus
echo "== cargo test"
cargo test --workspace
echo "== end-to-end (pytest)"
.venv/bin/python -m pytest tests -q -p no:cacheprovider
