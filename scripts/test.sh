#!/usr/bin/env bash
# Run every test: Rust unit and integration tests, then the FMUs under fmpy.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --install
cargo test --workspace --release
cargo run --release -q -p ipc-cli -- bundle
.venv/bin/python -m pytest -q tests/python
