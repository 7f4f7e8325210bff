#!/usr/bin/env bash
# get-data.sh: fetch the two public real recordings the tests and the README use into
# data/real/ (ignored by git), from their GitHub repositories at pinned commits, and check
# every file against data/SHA256SUMS (committed; `cd data/real && sha256sum -c ../SHA256SUMS`).
#
#   scripts/get-data.sh            fetch what is missing or wrong; files already right stay
#   scripts/get-data.sh --check    verify what is in data/real, download nothing
#   scripts/get-data.sh --help
#
# What lands in data/real (43 files, the same as ../shared/data/real less its README files):
#   cartpole-ini/episodes/Experiment-0.csv .. Experiment-39.csv, cartpole-ini/LICENSE (MIT),
#   cartpole-ini/CartPole_config_savefile.yml
#       GitHub SensorsINI/CartPoleSimulation, commit 29631817d1887ec46c4006a2ef144f35c2792d5d,
#       SI_Toolkit_ApplicationSpecificFiles/Experiments/PhysicalData-1/Recordings V1/Train/
#       (the yml is one folder up, in "Recordings V1/"; LICENSE is the repository's root one),
#       copied unchanged.
#   single_pendulum_free_swing.csv
#       GitHub dynamicslab/MultiArm-Pendulum (MIT, (c) 2022 dynamicslab, arXiv:2205.06231),
#       commit 78ed9353702f1f9e92c74d3bb671a7804fb41fb0,
#       ParameterEstimation/SinglePendulum/SinglePendulumDataForParameterEstimation.mat
#       (its SHA-256 is checked below), turned into CSV by scripts/free_swing_from_mat.py:
#       the 4 identification and 2 validation pieces joined in time order, printed as
#       time %.3f, theta %.8f, theta_dot %.6f. Needs python3 (standard library only).
#
# All or nothing: everything is downloaded into a temporary folder next to data/real and
# every hash is checked there; only when all are right are the files moved into data/real.
# A failed, partial or wrong download changes nothing and names the file.
#
# Environment:
#   IPC_DATA_DIR      destination (default: data/real in this repository)
#   IPC_DATA_MIRROR   base URL (file://, http://, https://) or a local directory laid out like
#                     data/real (e.g. a lab's own copy, or ../shared/data/real); used instead of
#                     GitHub, files are fetched as they are and checked against the same hashes
#   IPC_DATA_RAW_BASE base of the GitHub raw URLs (default https://raw.githubusercontent.com),
#                     for a mirror laid out as OWNER/REPO/COMMIT/PATH
#   IPC_DATA_FETCHER  curl or python3 (default: curl if present, else python3 urllib)
#
# Exit codes: 0 all files present and right; 1 a file failed (hash mismatch, HTTP error,
# missing from the source; with --check: missing or wrong); 2 usage error or a needed tool
# missing; 3 no network (the source could not be reached: DNS or connection failure).
set -uo pipefail

ME=get-data
REPO_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
SUMS="$REPO_ROOT/data/SHA256SUMS"
JOIN="$REPO_ROOT/scripts/free_swing_from_mat.py"
DEST=${IPC_DATA_DIR:-$REPO_ROOT/data/real}
MIRROR=${IPC_DATA_MIRROR:-}
RAW_BASE=${IPC_DATA_RAW_BASE:-https://raw.githubusercontent.com}

CARTPOLE_REPO=SensorsINI/CartPoleSimulation
CARTPOLE_COMMIT=29631817d1887ec46c4006a2ef144f35c2792d5d
CARTPOLE_DIR="SI_Toolkit_ApplicationSpecificFiles/Experiments/PhysicalData-1/Recordings V1"
SWING_REPO=dynamicslab/MultiArm-Pendulum
SWING_COMMIT=78ed9353702f1f9e92c74d3bb671a7804fb41fb0
SWING_MAT=ParameterEstimation/SinglePendulum/SinglePendulumDataForParameterEstimation.mat
SWING_MAT_SHA256=f3b8cdda4a6e86405ec37ff32b98be76fd37806a609cba7870628c1e40377a98

usage() { sed -n '2,/^set -uo/{/^set -uo/d;s/^# \{0,1\}//;p}' "${BASH_SOURCE[0]}"; }
say() { printf '%s: %s\n' "$ME" "$*"; }
die() { local code=$1; shift; say "$*" >&2; exit "$code"; }

CHECK_ONLY=0
for arg in "$@"; do
    case $arg in
        --check) CHECK_ONLY=1 ;;
        -h|--help) usage; exit 0 ;;
        *) say "unknown argument: $arg (try --help)" >&2; exit 2 ;;
    esac
done

[ -r "$SUMS" ] || die 2 "missing $SUMS"

# ---- tools -------------------------------------------------------------------------------
if command -v sha256sum >/dev/null 2>&1; then
    sha256_of() { sha256sum -- "$1" | cut -d' ' -f1; }
elif command -v shasum >/dev/null 2>&1; then
    sha256_of() { shasum -a 256 -- "$1" | cut -d' ' -f1; }
elif command -v python3 >/dev/null 2>&1; then
    sha256_of() { python3 -c 'import hashlib,sys; print(hashlib.sha256(open(sys.argv[1],"rb").read()).hexdigest())' "$1"; }
else
    die 2 "need sha256sum, shasum or python3 to check the files"
fi

# Percent-encode a path (keeps / and the unreserved characters), e.g. a space becomes %20.
urlencode() {
    local s=$1 out='' c i
    for ((i = 0; i < ${#s}; i++)); do
        c=${s:i:1}
        case $c in
            [A-Za-z0-9/._~-]) out+=$c ;;
            *) out+=$(printf '%%%02X' "'$c") ;;
        esac
    done
    printf '%s' "$out"
}

# ---- what should be there ----------------------------------------------------------------
NAMES=() HASHES=()
while read -r hash name; do
    [ -n "${hash:-}" ] || continue
    HASHES+=("$hash") NAMES+=("$name")
done <"$SUMS"

relative_dest() { case $DEST in "$REPO_ROOT"/*) printf '%s' "${DEST#"$REPO_ROOT"/}" ;; *) printf '%s' "$DEST" ;; esac; }
SHOWN_DEST=$(relative_dest)

NEED=() NEED_HASH=()
n_ok=0
for i in "${!NAMES[@]}"; do
    f="$DEST/${NAMES[i]}"
    if [ -f "$f" ]; then
        got=$(sha256_of "$f")
        if [ "$got" = "${HASHES[i]}" ]; then
            n_ok=$((n_ok + 1))
            continue
        fi
        say "WRONG   ${NAMES[i]}: expected sha256 ${HASHES[i]}, got $got$([ $CHECK_ONLY = 1 ] || echo '; fetching it again')"
    else
        [ $CHECK_ONLY = 1 ] && say "MISSING ${NAMES[i]}"
    fi
    NEED+=("${NAMES[i]}") NEED_HASH+=("${HASHES[i]}")
done

if [ $CHECK_ONLY = 1 ]; then
    if [ ${#NEED[@]} = 0 ]; then
        say "$SHOWN_DEST: all ${#NAMES[@]} files present, SHA-256 right"
        exit 0
    fi
    say "$SHOWN_DEST: ${#NEED[@]} of ${#NAMES[@]} files missing or wrong (run scripts/get-data.sh)"
    exit 1
fi

if [ ${#NEED[@]} = 0 ]; then
    say "$SHOWN_DEST: up to date (${#NAMES[@]} files, SHA-256 right); nothing downloaded"
    exit 0
fi

# ---- how to download ---------------------------------------------------------------------
FETCHER=${IPC_DATA_FETCHER:-}
if [ -z "$FETCHER" ]; then
    if command -v curl >/dev/null 2>&1; then FETCHER=curl
    elif command -v python3 >/dev/null 2>&1; then FETCHER=python3
    else die 2 "need curl or python3 to download"; fi
fi
case $FETCHER in
    curl|python3) command -v "$FETCHER" >/dev/null 2>&1 || die 2 "IPC_DATA_FETCHER=$FETCHER is not installed" ;;
    *) die 2 "IPC_DATA_FETCHER must be curl or python3, not '$FETCHER'" ;;
esac

# fetch_all LIST: LIST has one "URL<Tab>OUT" line a file. Returns 0 when all arrived, else
# 3 (no network) or 1 (any other failure), with FAIL_AT (the failing line, from 1) and FETCH_ERR.
FETCH_ERR= FAIL_AT=
fetch_all() {
    local list=$1 url out rc n=0 reply
    if [ "$FETCHER" = curl ]; then
        while IFS=$'\t' read -r url out; do
            n=$((n + 1)) rc=0
            FETCH_ERR=$(curl -fsSL --connect-timeout 20 --retry 2 -o "$out" -- "$url" 2>&1) || rc=$?
            [ $rc = 0 ] && continue
            FAIL_AT=$n
            FETCH_ERR=$(printf '%s\n' "$FETCH_ERR" | sed -n '$s/^curl: ([0-9]*) //p')  # last line, without "curl: (N) "
            case $rc in
                5|6|7|28|35|45|52|55|56) return 3 ;;  # proxy/host not resolved, no connection, timeout, TLS connect, connection broken
                *) return 1 ;;
            esac
        done <"$list"
        return 0
    fi
    # python3 urllib: one process for all the files.
    rc=0
    reply=$(python3 -c '
import socket, sys, urllib.error, urllib.request
def fail(n, code, why):
    print("%d\t%s" % (n, why)); sys.exit(code)
for n, line in enumerate(open(sys.argv[1], encoding="utf-8"), 1):
    url, out = line.rstrip("\n").split("\t")
    try:
        with urllib.request.urlopen(url, timeout=60) as r, open(out, "wb") as f:
            while True:
                block = r.read(1 << 16)
                if not block:
                    break
                f.write(block)
    except urllib.error.HTTPError as e:
        fail(n, 1, "HTTP %d %s" % (e.code, e.reason))
    except urllib.error.URLError as e:
        local = url.startswith("file:")
        network = isinstance(e.reason, (socket.gaierror, socket.timeout, ConnectionError, TimeoutError)) \
            or (isinstance(e.reason, OSError) and not local)
        fail(n, 3 if network else 1, e.reason)
    except (socket.timeout, TimeoutError, ConnectionError) as e:
        fail(n, 3, e)
    except OSError as e:
        fail(n, 1, e)
' "$list" 2>&1) || rc=$?
    FAIL_AT=${reply%%$'\t'*} FETCH_ERR=${reply#*$'\t'}
    case $FAIL_AT in ''|*[!0-9]*) FAIL_AT=1 FETCH_ERR=${reply##*$'\n'} ;; esac  # python3 itself failed
    return $rc
}

if [ -n "$MIRROR" ]; then
    case $MIRROR in
        file://*|http://*|https://*) BASE=${MIRROR%/} ;;
        *)
            [ -d "$MIRROR" ] || die 2 "IPC_DATA_MIRROR is neither a URL nor a directory: $MIRROR"
            BASE="file://$(urlencode "$(cd "$MIRROR" && pwd)")"
            ;;
    esac
    SOURCE_DESC="mirror $BASE"
else
    BASE=
    SOURCE_DESC="GitHub ($RAW_BASE)"
    for name in "${NEED[@]}"; do
        if [ "$name" = single_pendulum_free_swing.csv ]; then
            command -v python3 >/dev/null 2>&1 ||
                die 2 "python3 is needed to turn dynamicslab's MAT file into single_pendulum_free_swing.csv"
        fi
    done
fi

raw_url() { printf '%s/%s/%s/%s' "${RAW_BASE%/}" "$1" "$2" "$(urlencode "$3")"; }

# Where one file of data/real comes from on GitHub: prints the URL (empty if unknown).
github_url() {
    case $1 in
        cartpole-ini/LICENSE) raw_url $CARTPOLE_REPO $CARTPOLE_COMMIT LICENSE ;;
        cartpole-ini/CartPole_config_savefile.yml)
            raw_url $CARTPOLE_REPO $CARTPOLE_COMMIT "$CARTPOLE_DIR/CartPole_config_savefile.yml" ;;
        cartpole-ini/episodes/Experiment-*.csv)
            raw_url $CARTPOLE_REPO $CARTPOLE_COMMIT "$CARTPOLE_DIR/Train/${1#cartpole-ini/episodes/}" ;;
        single_pendulum_free_swing.csv) raw_url $SWING_REPO $SWING_COMMIT "$SWING_MAT" ;;
    esac
}

# ---- download into a temporary folder ----------------------------------------------------
PARENT=$(dirname "$DEST")
if [ -d "$PARENT" ] && [ -w "$PARENT" ]; then
    TMP=$(mktemp -d "$PARENT/.get-data.XXXXXX") || die 2 "cannot make a temporary folder in $PARENT"
else
    TMP=$(mktemp -d "${TMPDIR:-/tmp}/ipc-get-data.XXXXXX") || die 2 "cannot make a temporary folder"
fi
trap 'rm -rf -- "$TMP"' EXIT
trap 'exit 130' INT TERM

say "fetching ${#NEED[@]} of ${#NAMES[@]} files from $SOURCE_DESC ($n_ok already up to date)"
URLS=() GOT=()
: >"$TMP/list"
for i in "${!NEED[@]}"; do
    name=${NEED[i]}
    mkdir -p "$(dirname "$TMP/files/$name")"
    if [ -n "$BASE" ]; then
        url="$BASE/$(urlencode "$name")"
        fetched="$TMP/files/$name"
    else
        url=$(github_url "$name")
        [ -n "$url" ] || die 1 "no known source for $name (listed in data/SHA256SUMS); nothing changed"
        if [ "$name" = single_pendulum_free_swing.csv ]; then
            mkdir -p "$TMP/src"
            fetched="$TMP/src/$(basename "$SWING_MAT")"
        else
            fetched="$TMP/files/$name"
        fi
    fi
    URLS+=("$url") GOT+=("$fetched")
    printf '%s\t%s\n' "$url" "$fetched" >>"$TMP/list"
done

rc=0
fetch_all "$TMP/list" || rc=$?
if [ $rc != 0 ]; then
    i=$((${FAIL_AT:-1} - 1))
    url=${URLS[i]:-?}
    if [ $rc = 3 ]; then
        host=$(printf '%s' "$url" | sed -E 's#^([A-Za-z]+://[^/]*).*#\1#')
        die 3 "no network: cannot reach $host (${FETCH_ERR:-connection failed}); nothing changed"
    fi
    die 1 "download failed: ${NEED[i]:-?} from $url (${FETCH_ERR:-error}); nothing changed"
fi

# The free swing from GitHub: check the MAT file, then join its pieces into the CSV.
for i in "${!NEED[@]}"; do
    [ "${GOT[i]}" = "$TMP/files/${NEED[i]}" ] && continue
    got=$(sha256_of "${GOT[i]}")
    [ "$got" = "$SWING_MAT_SHA256" ] ||
        die 1 "hash mismatch: $SWING_MAT (source of ${NEED[i]}): expected sha256 $SWING_MAT_SHA256, got $got; nothing changed"
    python3 "$JOIN" "${GOT[i]}" "$TMP/files/${NEED[i]}" ||
        die 1 "could not build ${NEED[i]} from $SWING_MAT; nothing changed"
done

# ---- verify everything, then move --------------------------------------------------------
bad=0
for i in "${!NEED[@]}"; do
    got=$(sha256_of "$TMP/files/${NEED[i]}")
    if [ "$got" != "${NEED_HASH[i]}" ]; then
        say "hash mismatch: ${NEED[i]}: expected sha256 ${NEED_HASH[i]}, got $got" >&2
        bad=$((bad + 1))
    fi
done
[ $bad = 0 ] || die 1 "$bad file(s) failed the SHA-256 check; nothing changed in $SHOWN_DEST"

for name in "${NEED[@]}"; do
    mkdir -p "$(dirname "$DEST/$name")" &&
        mv -f -- "$TMP/files/$name" "$DEST/$name" ||
        die 1 "could not move $name into $SHOWN_DEST"
done
say "$SHOWN_DEST: ${#NEED[@]} files fetched and verified, $n_ok were already up to date"
