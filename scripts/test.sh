#!/usr/bin/env bash
# Run every test: Rust unit and integration tests, then the FMUs under fmpy.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --install
cargo test --workspace --release
# The FMUs the python tests load: the libraries built for the glibc baseline (ipc bundle).
target/release/ipc bundle
.venv/bin/python -m pytest -q tests/python
