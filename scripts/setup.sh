#!/usr/bin/env bash
# Install what this project needs and is missing (idempotent), then run the main job.
#   bash scripts/setup.sh             install, bundle the FMUs, run the demo (target/report/)
#   bash scripts/setup.sh --install   install only (Debian packages, .venv, the `ipc` binary)
set -euo pipefail
cd "$(dirname "$0")/.."

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }
step() { echo "setup: $*"; }
SECONDS=0

# Debian packages: libclang for bindgen (fmi-sys), a C compiler, Python's venv module.
step "[1/4] Debian packages"
missing=()
dpkg -s libclang-dev >/dev/null 2>&1 || missing+=(libclang-dev)
command -v cc >/dev/null 2>&1 || missing+=(build-essential)
python3 -c 'import ensurepip, venv' >/dev/null 2>&1 || missing+=(python3-venv)
if [ ${#missing[@]} -gt 0 ]; then
  step "  installing ${missing[*]} (apt-get)"
  as_root apt-get update -qq
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq "${missing[@]}" >/dev/null
else
  step "  present"
fi
command -v cargo >/dev/null 2>&1 || { echo "setup: cargo not found; install Rust (rustup) first" >&2; exit 1; }

# Pinned Python environment inside the repository: fmpy is the FMI master of the tests; the
# sweep package python/ipc_sweep installed editable (its pins are the cluster's); cargo-zigbuild
# and zig (scripts/build-requirements.txt), with which `ipc bundle` builds the FMU libraries
# for an old glibc baseline.
step "[2/4] Python environment .venv"
req=tests/python/requirements.txt
build_req=scripts/build-requirements.txt
pins() { cat "$req" "$build_req" python/cluster-requirements.txt python/pyproject.toml; }
# pip's lines for each requirement, without its per-file noise (it draws no progress bar into a pipe).
pip_progress() { sed -un -e 's/^\(Collecting\|Installing\|Successfully\)/setup:   \1/p'; }
if [ ! -x .venv/bin/python ] || ! pins | cmp -s - .venv/requirements.installed; then
  step "  creating .venv from $req, $build_req and python/ (about 3 minutes)"
  rm -rf .venv
  python3 -m venv .venv
  if ! .venv/bin/pip install --disable-pip-version-check -r "$req" -r "$build_req" 2>&1 \
      | tee .venv/pip-install.log | pip_progress; then
    echo "setup: pip install failed; the end of its output (all of it in .venv/pip-install.log):" >&2
    tail -n 30 .venv/pip-install.log >&2
    exit 1
  fi
  .venv/bin/pip install -q --disable-pip-version-check --no-deps -e ./python
  .venv/bin/pip check -q >/dev/null || { .venv/bin/pip check >&2; exit 1; }
  pins > .venv/requirements.installed
else
  step "  up to date"
fi

# The `ipc` binary, linked into the first of ~/.local/bin and ~/.cargo/bin that is on PATH, so
# that `ipc` works as the README writes it; otherwise it stays target/release/ipc. One link
# serves every clone: the binary works on the checkout containing the current folder (its FMUs,
# its .venv), so relinking it to the clone that ran setup last is said, not silent.
step "[3/4] ipc (cargo build --release -p ipc-cli)"
cargo build --release -q -p ipc-cli
ipc="$PWD/target/release/ipc"
linked=""
for dir in "$HOME/.local/bin" "$HOME/.cargo/bin"; do
  case ":$PATH:" in *":$dir:"*) ;; *) continue ;; esac
  if [ -e "$dir/ipc" ] && [ ! -L "$dir/ipc" ]; then
    step "  $dir/ipc exists and is not a link made by this script: left alone"
    continue
  fi
  previous="$(readlink "$dir/ipc" 2>/dev/null || true)"
  if [ -n "$previous" ] && [ "$previous" != "$ipc" ]; then
    step "  $dir/ipc pointed to $previous (another checkout); relinked here, and in that checkout's"
    step "  folders ipc still uses that checkout's FMUs (ipc --help: where the FMUs are looked up)"
  fi
  mkdir -p "$dir" && ln -sfn "$ipc" "$dir/ipc" && linked="$dir/ipc" && break
done
if [ -n "$linked" ]; then
  step "  $linked -> $ipc"
else
  step "  neither ~/.local/bin nor ~/.cargo/bin is on PATH: run it as target/release/ipc"
fi

if [ "${1:-}" = "--install" ]; then
  step "installed in ${SECONDS} s"
  exit 0
fi

# The main job: build and check the FMUs, then the paper's simulation study through them.
step "[4/4] main job: ipc bundle, FMU check with fmpy, ipc demo"
"$ipc" bundle
.venv/bin/python scripts/check_fmus.py target/fmu
"$ipc" demo
step "done in ${SECONDS} s"
