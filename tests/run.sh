#!/usr/bin/env bash
# All the tests: Rust unit and integration tests, then the end-to-end checks with real clients
# (fmpy, rerun-sdk, pythonfmu) against the packaged FMUs and the runner.
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== Python clients (pinned, in .venv)"
bash tests/setup_venv.sh
echo "== build and package the FMUs"
# The Python package (python/) is built by maturin below only: a plain cargo build of it links
# pyo3 differently (maturin's PYO3_BUILD_EXTENSION_MODULE), which would rebuild pyo3 each way.
cargo build --workspace --exclude fmi-runner-py --bins --tests
cargo run --quiet -p fmu --bin package-fmus
echo "== cargo test"
cargo test --workspace --exclude fmi-runner-py
echo "== the Python package fmi_runner (debug build into .venv, sharing target/)"
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" maturin develop -m python/Cargo.toml
echo "== end-to-end (pytest)"
.venv/bin/python -m pytest tests -q -p no:cacheprovider
