#!/usr/bin/env bash
# Tests of scripts/get-data.sh without network: the script is pointed at local mirrors
# (IPC_DATA_MIRROR) and writes into a temporary destination (IPC_DATA_DIR), never into the
# repository's data/real (checked: it is the same before and after).
#
# The mirror is made from a copy of the recordings: $IPC_TEST_DATA_SOURCE if set, else
# ../shared/data/real next to the repository, else the repository's own data/real if it
# passes its check. Without any copy the tests that need one are skipped (said so); the
# others (help, usage, no network, --check) still run.
#
# Last line: "N passed, N failed"; exit 0 if none failed, 1 otherwise.
#   bash tests/scripts/test_get_data.sh
set -uo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
SCRIPT="$REPO/scripts/get-data.sh"
SUMS="$REPO/data/SHA256SUMS"
WORK=$(mktemp -d "${TMPDIR:-/tmp}/test-get-data.XXXXXX")
trap 'rm -rf -- "$WORK"' EXIT

passed=0 failed=0
ok() { passed=$((passed + 1)); printf 'ok     %s\n' "$1"; }
bad() { failed=$((failed + 1)); printf 'FAILED %s\n' "$1"; [ -z "${2:-}" ] || printf '       %s\n' "$2"; }
check() { local name=$1; shift; if "$@"; then ok "$name"; else bad "$name" "${WHY:-}"; fi; WHY=; }
WHY=

# run OUT_PREFIX [ENV=VALUE...] -- ARGS: runs the script with env, stores rc, stdout, stderr.
RC=0 OUT= ERR=
run() {
    local envs=()
    while [ $# -gt 0 ] && [ "$1" != -- ]; do envs+=("$1"); shift; done
    shift
    RC=0
    env "${envs[@]}" bash "$SCRIPT" "$@" >"$WORK/out" 2>"$WORK/err" || RC=$?
    OUT=$(cat "$WORK/out") ERR=$(cat "$WORK/err")
}

# state DIR: one line per file, "sha256  relative path", sorted (empty if DIR is absent).
state() { [ -d "$1" ] && (cd "$1" && find . -type f -print0 | sort -z | xargs -0r sha256sum); true; }
listed() { awk '{print "./" $2}' "$SUMS" | sort; }
files_in() { (cd "$1" && find . -type f | sort); }
# nothing_in PARENT: the destination's parent holds nothing (no data, no leftover temporary folder)
nothing_in() { [ -z "$(ls -A "$1")" ] || { WHY="left in $1: $(ls -A "$1" | tr '\n' ' ')"; return 1; }; }
has() { case $1 in *"$2"*) return 0 ;; esac; WHY="no '$2' in: $1"; return 1; }
rc_is() { [ "$RC" = "$1" ] || { WHY="exit code $RC, wanted $1; stderr: $ERR"; return 1; }; }
exact_and_right() {
    [ "$(files_in "$1")" = "$(listed)" ] || { WHY="file set differs from data/SHA256SUMS"; return 1; }
    (cd "$1" && sha256sum --quiet -c "$SUMS" >/dev/null 2>&1) || { WHY="sha256sum -c failed"; return 1; }
}

REPO_DATA_BEFORE=$(state "$REPO/data/real")

# ---- no copy of the recordings needed ----------------------------------------------------
run -- --help
check "--help exits 0 and documents --check, the mirror and the exit codes" \
    eval 'rc_is 0 && has "$OUT" --check && has "$OUT" IPC_DATA_MIRROR && has "$OUT" "Exit codes"'

run -- --bogus
check "an unknown argument exits 2" rc_is 2

for fetcher in curl python3; do
    command -v $fetcher >/dev/null 2>&1 || { echo "skip   $fetcher is not installed"; continue; }
    mkdir -p "$WORK/nonet-$fetcher"
    run IPC_DATA_DIR="$WORK/nonet-$fetcher/real" IPC_DATA_MIRROR=http://127.0.0.1:9/ IPC_DATA_FETCHER=$fetcher --
    check "unreachable base ($fetcher): exit 3, one 'no network' line, nothing written" \
        eval 'rc_is 3 && has "$ERR" "no network" && [ "$(printf "%s\n" "$ERR" | wc -l)" = 1 ] && nothing_in "$WORK/nonet-$fetcher"'
done

mkdir -p "$WORK/empty"
run IPC_DATA_DIR="$WORK/empty/real" -- --check
check "--check with nothing there: exit 1, names the missing files, writes nothing" \
    eval 'rc_is 1 && has "$OUT" "MISSING cartpole-ini/episodes/Experiment-0.csv" && has "$OUT" "MISSING single_pendulum_free_swing.csv" && nothing_in "$WORK/empty"'

# ---- with a local mirror -----------------------------------------------------------------
SOURCE=
for candidate in "${IPC_TEST_DATA_SOURCE:-}" "$REPO/../shared/data/real" "$REPO/data/real"; do
    [ -n "$candidate" ] && [ -d "$candidate" ] || continue
    if (cd "$candidate" && sha256sum --quiet -c "$SUMS" >/dev/null 2>&1); then SOURCE=$candidate; break; fi
    echo "note   $candidate does not match data/SHA256SUMS, not used as the mirror"
done

if [ -z "$SOURCE" ]; then
    echo "skip   the mirror tests: no copy of the recordings (set IPC_TEST_DATA_SOURCE, or run scripts/get-data.sh)"
else
    MIRROR="$WORK/mirror"
    cp -R "$SOURCE" "$MIRROR" && chmod -R u+w "$MIRROR"
    MIRROR_URL="file://$MIRROR"   # mktemp paths have no characters that need encoding

    mkdir -p "$WORK/good"
    run IPC_DATA_DIR="$WORK/good/real" IPC_DATA_MIRROR="$MIRROR_URL" --
    check "good mirror (file:// URL): exit 0, data/real holds exactly the listed files, hashes right" \
        eval 'rc_is 0 && exact_and_right "$WORK/good/real"'
    check "good mirror: no temporary folder left next to the destination" \
        eval '[ "$(ls -A "$WORK/good")" = real ] || { WHY="$(ls -A "$WORK/good")"; false; }'

    run IPC_DATA_DIR="$WORK/good/real" -- --check
    check "--check after a good fetch: exit 0" eval 'rc_is 0 && has "$OUT" "all 43 files present"'

    touch "$WORK/stamp"; sleep 1
    run IPC_DATA_DIR="$WORK/good/real" IPC_DATA_MIRROR="$MIRROR_URL" --
    check "second run: 'up to date', nothing downloaded or rewritten" \
        eval 'rc_is 0 && has "$OUT" "up to date" && [ -z "$(find "$WORK/good/real" -type f -newer "$WORK/stamp")" ]'

    mkdir -p "$WORK/dir"
    run IPC_DATA_DIR="$WORK/dir/real" IPC_DATA_MIRROR="$MIRROR" IPC_DATA_FETCHER=python3 --
    check "good mirror as a plain directory, python3 urllib: exit 0, exact and right" \
        eval 'rc_is 0 && exact_and_right "$WORK/dir/real"'

    # A corrupted mirror: one episode one byte longer.
    BADM="$WORK/badmirror"
    cp -R "$MIRROR" "$BADM"
    printf 'x' >>"$BADM/cartpole-ini/episodes/Experiment-7.csv"
    want=$(awk '$2 == "cartpole-ini/episodes/Experiment-7.csv" {print $1}' "$SUMS")
    got=$(sha256sum "$BADM/cartpole-ini/episodes/Experiment-7.csv" | cut -d' ' -f1)
    for fetcher in curl python3; do
        command -v $fetcher >/dev/null 2>&1 || continue
        mkdir -p "$WORK/bad-$fetcher"
        run IPC_DATA_DIR="$WORK/bad-$fetcher/real" IPC_DATA_MIRROR="file://$BADM" IPC_DATA_FETCHER=$fetcher --
        check "corrupted mirror ($fetcher): exit 1, names the file with expected and got hash, writes nothing" \
            eval 'rc_is 1 && has "$ERR" "hash mismatch: cartpole-ini/episodes/Experiment-7.csv: expected sha256 $want, got $got" && nothing_in "$WORK/bad-$fetcher"'
    done

    # Partly present destination + corrupted mirror: the good file is not moved in either.
    cp -R "$WORK/good/real" "$WORK/part" && rm "$WORK/part/cartpole-ini/LICENSE" "$WORK/part/cartpole-ini/episodes/Experiment-7.csv"
    before=$(state "$WORK/part")
    run IPC_DATA_DIR="$WORK/part" IPC_DATA_MIRROR="file://$BADM" --
    check "two files missing, one of them corrupt in the mirror: exit 1, destination unchanged (all or nothing)" \
        eval 'rc_is 1 && has "$OUT" "fetching 2 of 43" && [ "$(state "$WORK/part")" = "$before" ] || { WHY="${WHY:-destination changed}"; false; }'
    run IPC_DATA_DIR="$WORK/part" IPC_DATA_MIRROR="file://$MIRROR" --
    check "then a good mirror fetches just those two" \
        eval 'rc_is 0 && has "$OUT" "2 files fetched" && exact_and_right "$WORK/part"'

    # A file missing from the mirror.
    rm "$BADM/cartpole-ini/LICENSE"
    mkdir -p "$WORK/miss"
    run IPC_DATA_DIR="$WORK/miss/real" IPC_DATA_MIRROR="file://$BADM" --
    check "a file missing from the mirror: exit 1, names it, writes nothing" \
        eval 'rc_is 1 && has "$ERR" "download failed: cartpole-ini/LICENSE" && nothing_in "$WORK/miss"'

    # --check on a tampered copy.
    sed -i '3s/1/2/' "$WORK/dir/real/single_pendulum_free_swing.csv"
    run IPC_DATA_DIR="$WORK/dir/real" -- --check
    check "--check on a tampered file: exit 1, names it as WRONG" \
        eval 'rc_is 1 && has "$OUT" "WRONG   single_pendulum_free_swing.csv" && has "$OUT" "1 of 43"'
    run IPC_DATA_DIR="$WORK/dir/real" IPC_DATA_MIRROR="file://$MIRROR" --
    check "a fetch replaces the tampered file (and only it)" \
        eval 'rc_is 0 && has "$OUT" "1 files fetched" && exact_and_right "$WORK/dir/real"'
fi

check "the repository's own data/real is untouched" eval '[ "$(state "$REPO/data/real")" = "$REPO_DATA_BEFORE" ]'

echo "$passed passed, $failed failed"
[ "$failed" = 0 ]
