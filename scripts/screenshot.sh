#!/usr/bin/env bash
# Screenshot of a report page in a real browser (headless Chromium), to check how it renders:
#   bash scripts/screenshot.sh PAGE.html OUT.png [WIDTH [HEIGHT]]
# Installs Debian's `chromium` package with apt when no Chromium is found (needs root or sudo).
# HEIGHT defaults to 4000 px so that a long report is seen whole; the page's own width is 1000 px.
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: $0 PAGE.html OUT.png [WIDTH [HEIGHT]]" >&2
    exit 2
fi
page=$1 out=$2 width=${3:-1200} height=${4:-4000}
if [ ! -f "$page" ]; then
    echo "$0: $page does not exist (ipc demo writes target/report/index.html, ipc sweep DIR/report.html)" >&2
    exit 1
fi
browser=$(command -v chromium || command -v chromium-browser || command -v google-chrome || true)
if [ -z "$browser" ]; then
    echo "$0: no Chromium found; installing Debian's chromium package" >&2
    sudo_=""
    [ "$(id -u)" -ne 0 ] && sudo_=sudo
    $sudo_ apt-get install -y --no-install-recommends chromium >&2 \
        || { echo "$0: could not install chromium; install it with: sudo apt-get install chromium" >&2; exit 1; }
    browser=$(command -v chromium)
fi
url="file://$(realpath "$page")"
mkdir -p "$(dirname "$out")"
# --no-sandbox: containers and root shells have no user namespaces for the sandbox.
"$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars \
    --window-size="$width,$height" --screenshot="$(realpath -m "$out")" "$url" 2>/dev/null
[ -s "$out" ] || { echo "$0: chromium wrote no screenshot to $out" >&2; exit 1; }
echo "$out"
