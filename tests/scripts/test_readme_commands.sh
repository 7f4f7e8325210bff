#!/usr/bin/env bash
# Runs the commands of the README and of its chapters as written, in document order, from the
# repository root: every fenced block marked sh, bash or shell runs as one bash script with
# `set -e` (so the first failing line fails the block), every python block with .venv/bin/python.
# Other fences (text, toml, yaml, ...) are output or file contents, not commands. A fence without
# a language fails the test, since it could hide a command.
#
# A block that cannot run here is marked in the Markdown source, on the line before its fence:
#   <!-- readme-test: skip: WHY -->                the whole block
#   <!-- readme-test: skip-line "LINE": WHY -->    that exact line of the block (e.g. test.sh itself)
#   <!-- readme-test: slow: WHY -->                run only with IPC_README_TEST_SLOW=1
# Every skip is listed with its reason at the end.
#
# What differs from a reader's shell, and why:
# - `ipc` is this checkout's target/release/ipc (a link first on PATH), whatever ipc the user's
#   PATH holds, so the test checks this checkout.
# - HOME is a scratch folder (CARGO_HOME, RUSTUP_HOME and the caches kept), so that
#   scripts/setup.sh does not relink the user's ~/.local/bin/ipc or ~/.cargo/bin/ipc here.
# - A fresh clone has no outputs yet: before a block runs, each `--out DIR` it names inside
#   target/ is removed (ipc sweep refuses a DIR holding a finished sweep).
# - IPC_DATA_MIRROR=../shared/data/real when that folder exists and the variable is unset, so
#   `bash scripts/get-data.sh` needs no network where a local copy exists. Without any copy the
#   blocks that name data/real or get-data.sh are skipped and listed (they run, and fail, under
#   CI=true).
# Commands must leave the tracked files as they were: `git status` before and after must agree.
#
# Last line: "N passed, N failed, N skipped"; exit 0 if none failed, 1 otherwise.
#   bash tests/scripts/test_readme_commands.sh [FILE.md...]   (default: README.md and docs/ chapters)
set -uo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$REPO"
WORK=$(mktemp -d "${TMPDIR:-/tmp}/test-readme.XXXXXX")
trap 'rm -rf -- "$WORK"' EXIT

if [ $# -gt 0 ]; then
    FILES=("$@")
else
    FILES=(README.md docs/identify.md docs/sweep.md docs/hardware.md docs/benchmarks.md docs/platforms.md)
fi

# extract FILE OUTDIR: one numbered script per block (NNN.sh / NNN.py) and a line in
# OUTDIR/index: "NNN<TAB>kind<TAB>FILE:LINE<TAB>note", kind one of run, skip, slow, bad.
extract() {
    python3 - "$1" "$2" <<'PY'
import os, re, sys
path, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
index = open(os.path.join(out, "index"), "a")
n = len(open(os.path.join(out, "index")).read().splitlines()) if os.path.getsize(os.path.join(out, "index")) else 0
lines = open(path, encoding="utf-8").read().split("\n")
shell, python = {"sh", "bash", "shell"}, {"python", "py", "python3"}
directive = re.compile(r"^<!-- readme-test: (skip|slow|skip-line)(?: \"(.*)\")?: (.*) -->$")
i, pending = 0, []
while i < len(lines):
    line = lines[i]
    m = directive.match(line.strip())
    if m:
        pending.append(m.groups())
        i += 1
        continue
    fence = re.match(r"^(```+)\s*(\S*)\s*$", line)
    if not fence:
        if line.strip():
            pending = []            # a directive applies to the fence right after it
        i += 1
        continue
    ticks, lang = fence.group(1), fence.group(2).lower()
    start = i + 1
    j = start
    while j < len(lines) and not lines[j].startswith(ticks):
        j += 1
    body = lines[start:j]
    where = f"{path}:{start}"
    i = j + 1
    if lang == "":
        n += 1
        index.write(f"{n:03d}\tbad\t{where}\ta fence without a language: mark it text, or sh if it is a command\n")
        pending = []
        continue
    if lang not in shell | python:
        pending = []
        continue
    n += 1
    kind, notes = "run", []
    for what, text, why in pending:
        if what == "skip":
            kind, notes = "skip", [why]
        elif what == "slow" and kind == "run":
            kind, notes = "slow", [why]
        elif what == "skip-line":
            if text not in body:
                kind, notes = "bad", [f"skip-line \"{text}\" is no line of the block"]
                break
            body = [l for l in body if l != text]
            notes.append(f"line \"{text}\" not run: {why}")
    pending = []
    ext = "py" if lang in python else "sh"
    with open(os.path.join(out, f"{n:03d}.{ext}"), "w") as f:
        f.write("\n".join(body) + "\n")
    index.write(f"{n:03d}\t{kind}\t{where}\t{'; '.join(notes)}\n")
PY
}

# The environment of the blocks (see the header).
REAL_HOME=$HOME
mkdir -p "$WORK/bin" "$WORK/home"
ln -s "$REPO/target/release/ipc" "$WORK/bin/ipc"
export CARGO_HOME="${CARGO_HOME:-$REAL_HOME/.cargo}" RUSTUP_HOME="${RUSTUP_HOME:-$REAL_HOME/.rustup}"
export XDG_CACHE_HOME="${XDG_CACHE_HOME:-$REAL_HOME/.cache}"
export HOME="$WORK/home" PATH="$WORK/bin:$PATH"
if [ -z "${IPC_DATA_MIRROR:-}" ] && [ -d "$REPO/../shared/data/real" ]; then
    export IPC_DATA_MIRROR="$REPO/../shared/data/real"
    echo "readme-test: IPC_DATA_MIRROR=$IPC_DATA_MIRROR (get-data.sh copies from there)"
fi

# Without a copy of the recordings (data/real incomplete, no ../shared) the blocks that need them
# are skipped, said so, as the other tests do; under CI (CI=true) they run, and fail.
NO_DATA=""
if [ -z "${IPC_DATA_MIRROR:-}" ] && [ "${CI:-}" != true ] \
    && ! bash scripts/get-data.sh --check >/dev/null 2>&1; then
    NO_DATA="the recordings are not in data/real and there is no ../shared/data/real (run bash scripts/get-data.sh)"
fi

passed=0 failed=0 skipped=0
skips=()
failures=()

# fresh_outputs SCRIPT: remove each `--out DIR` the block names, when DIR is inside target/.
fresh_outputs() {
    local dir
    for dir in $(grep -oE -- '--out[ =][^ ]+' "$1" | sed -E 's/^--out[ =]//'); do
        case "$(realpath -m -- "$dir")" in
            "$REPO"/target/*) rm -rf -- "$dir" ;;
        esac
    done
}

run_blocks() {
    local dir=$1 num kind where note script rc t0
    while IFS=$'\t' read -r num kind where note; do
        script=$(ls "$dir/$num".* 2>/dev/null)
        case $kind in
            bad)
                failed=$((failed + 1)); failures+=("$where: $note")
                printf 'FAILED %s: %s\n' "$where" "$note"; continue ;;
            skip)
                skipped=$((skipped + 1)); skips+=("$where: $note"); continue ;;
            slow)
                if [ "${IPC_README_TEST_SLOW:-}" != 1 ]; then
                    skipped=$((skipped + 1)); skips+=("$where: slow ($note); IPC_README_TEST_SLOW=1 runs it")
                    continue
                fi ;;
        esac
        # a run block's note says which of its lines were left out
        if [ "$kind" = run ] && [ -n "$note" ]; then skips+=("$where: $note"); fi
        if [ -n "$NO_DATA" ] && grep -qE 'data/real|get-data\.sh' "$script"; then
            skipped=$((skipped + 1)); skips+=("$where: $NO_DATA"); continue
        fi
        fresh_outputs "$script"
        t0=$SECONDS
        rc=0
        case $script in
            *.py)
                if [ ! -x .venv/bin/python ]; then
                    failed=$((failed + 1)); failures+=("$where: no .venv/bin/python (bash scripts/setup.sh makes it)")
                    printf 'FAILED %s: no .venv\n' "$where"; continue
                fi
                timeout 600 .venv/bin/python "$script" >"$WORK/out" 2>&1 || rc=$? ;;
            *)  timeout 600 bash -e "$script" >"$WORK/out" 2>&1 || rc=$? ;;
        esac
        if [ $rc = 0 ]; then
            passed=$((passed + 1)); printf 'ok     %s (%d s)\n' "$where" $((SECONDS - t0))
        else
            failed=$((failed + 1)); failures+=("$where: exit $rc")
            printf 'FAILED %s: exit %d after %d s; the end of its output:\n' "$where" "$rc" $((SECONDS - t0))
            tail -n 15 "$WORK/out" | sed 's/^/       /'
        fi
    done <"$dir/index"
}

# The runner must be able to fail: a scratch page with a failing command, a skipped one and a
# fence without a language must give 1 passed, 2 failed, 1 skipped.
selfcheck() {
    local page="$WORK/selfcheck.md" dir="$WORK/selfcheck"
    printf '%s\n' '```sh' 'true' '```' '```sh' 'false' 'true' '```' \
        '<!-- readme-test: skip: self-check -->' '```sh' 'false' '```' '```' 'false' '```' >"$page"
    mkdir -p "$dir"; : >"$dir/index"
    extract "$page" "$dir"
    local p=$passed f=$failed s=$skipped
    passed=0 failed=0 skipped=0; skips=() failures=()
    run_blocks "$dir" >/dev/null
    local got="$passed $failed $skipped"
    passed=$p failed=$f skipped=$s; skips=() failures=()
    if [ "$got" != "1 2 1" ]; then
        echo "FAILED the runner's self-check: got passed/failed/skipped $got, wanted 1 2 1"
        exit 1
    fi
    echo "ok     the runner's self-check (a failing block and a fence without a language fail)"
}
selfcheck

before=$(git status --porcelain)
blocks="$WORK/blocks"
mkdir -p "$blocks"; : >"$blocks/index"
for f in "${FILES[@]}"; do
    [ -f "$f" ] || { echo "FAILED $f: no such file"; failed=$((failed + 1)); continue; }
    extract "$f" "$blocks"
done
run_blocks "$blocks"
after=$(git status --porcelain)
if [ "$before" != "$after" ]; then
    failed=$((failed + 1))
    echo "FAILED the commands changed tracked files (git status before and after differ):"
    diff <(echo "$before") <(echo "$after") | sed 's/^/       /'
fi

if [ ${#skips[@]} -gt 0 ]; then
    echo "not run, and why:"
    printf '  %s\n' "${skips[@]}"
fi
echo "$passed passed, $failed failed, $skipped skipped"
[ "$failed" = 0 ]
