#!/usr/bin/env bash
# Run the shell tests of the project's scripts (tests/scripts/test_*.sh), each in turn.
set -euo pipefail
cd "$(dirname "$0")"
status=0
for t in test_*.sh; do
  [ -e "$t" ] || continue
  echo "tests/scripts: $t"
  bash "$t" || status=1
done
exit $status
