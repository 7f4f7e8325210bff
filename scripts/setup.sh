#!/usr/bin/env bash
# Install what this project needs and is missing (idempotent), then run the main job.
#   bash scripts/setup.sh             install, bundle the FMUs, run the demo (target/report/)
#   bash scripts/setup.sh --install   install only
set -euo pipefail
cd "$(dirname "$0")/.."

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

# Debian packages: libclang for bindgen (fmi-sys), a C compiler, Python's venv module.
missing=()
dpkg -s libclang-dev >/dev/null 2>&1 || missing+=(libclang-dev)
command -v cc >/dev/null 2>&1 || missing+=(build-essential)
python3 -c 'import ensurepip, venv' >/dev/null 2>&1 || missing+=(python3-venv)
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  as_root apt-get update -qq
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq "${missing[@]}" >/dev/null
fi
command -v cargo >/dev/null 2>&1 || { echo "setup: cargo not found; install Rust (rustup) first" >&2; exit 1; }

# Pinned Python environment inside the repository (fmpy is the FMI master of the tests), and the
# sweep package python/ipc_sweep installed editable into it (its pins are the cluster's).
req=tests/python/requirements.txt
pins() { cat "$req" python/cluster-requirements.txt python/pyproject.toml; }
if [ ! -x .venv/bin/python ] || ! pins | cmp -s - .venv/requirements.installed; then
  echo "setup: creating .venv from $req and python/"
  rm -rf .venv
  python3 -m venv .venv
  .venv/bin/pip install -q --disable-pip-version-check -r "$req"
  .venv/bin/pip install -q --disable-pip-version-check --no-deps -e ./python
  .venv/bin/pip check -q >/dev/null || { .venv/bin/pip check >&2; exit 1; }
  pins > .venv/requirements.installed
fi

[ "${1:-}" = "--install" ] && exit 0

# The main job: build and check the FMUs, then the paper's simulation study through them.
cargo run --release -q -p ipc-cli -- bundle
.venv/bin/python scripts/check_fmus.py target/fmu
cargo run --release -q -p ipc-cli -- demo
