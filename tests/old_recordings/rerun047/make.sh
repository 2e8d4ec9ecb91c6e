#!/usr/bin/env bash
# Regenerate the schema-2 / rerun-sdk 0.47 fixtures. Only needed if they are lost: they are what mrd at
# c639d5e (the last commit writing schema 2) wrote, and must never be rewritten by a newer mrd.
#
#   git worktree add /tmp/mrd-c639d5e c639d5e
#   (cd /tmp/mrd-c639d5e && python3 -m venv .venv && .venv/bin/pip install -c requirements/ci.lock -e .)
#   tests/old_recordings/rerun047/make.sh /tmp/mrd-c639d5e
set -euo pipefail
BASE=${1:?path of the worktree at c639d5e (with .venv)}
HERE=$(cd "$(dirname "$0")" && pwd)
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
"$BASE/.venv/bin/python" "$HERE/make047.py"
# the expected answer: every table `mrd analyze` writes, computed by the old release from these files
"$BASE/.venv/bin/mrd" analyze ./*.rrd -o expected --format csv -j 1 > /dev/null
rm -rf "$HERE/expected"
mv expected "$HERE/expected"
for f in ./*.rrd; do
    xz -9e -c "$f" > "$HERE/$(basename "$f").xz"
done
ls -l "$HERE" "$HERE/expected"
