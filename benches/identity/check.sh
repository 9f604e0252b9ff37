#!/usr/bin/env bash
# Byte-identity check of the scores across a refactoring: runs the quickstart, the
# bundled `score` example and thesis Tables 4.1/4.2 (SHREC'10; skipped with a message when
# the data folder is absent) from an empty cache and compares each scores.csv with the
# copy in benches/identity/expected/. `--update` rewrites those copies instead.
#
#   benches/identity/check.sh [--update] [DATA_ROOT]    (DATA_ROOT default ../shared/data)
#
# Environment: SHAPEPRINT (the binary, default target/release/shapeprint).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$here/../.."
update=0
if [ "${1:-}" = "--update" ]; then
  update=1
  shift
fi
data="${1:-$root/../shared/data}"
bin="${SHAPEPRINT:-$root/target/release/shapeprint}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
status=0

compare() { # name, produced scores.csv
  local want="$here/expected/$1.csv"
  if [ "$update" = 1 ]; then
    mkdir -p "$here/expected"
    cp "$2" "$want"
    echo "$1: expected copy updated"
  elif cmp -s "$2" "$want"; then
    echo "$1: identical"
  else
    echo "$1: DIFFERS from $want"
    diff "$want" "$2" | head -20 || true
    status=1
  fi
}

"$bin" run "$root/experiments/quickstart.toml" --cache "$work/cache" --out "$work/quickstart" > "$work/log" 2>&1
compare quickstart "$work/quickstart/scores.csv"

e="$root/examples/score"
"$bin" score --classes "$e/classes.cla" --poses "$e/poses.txt" --order id \
  --out "$work/score-example" "$e/method-a.txt" "$e/method-b.bin" "$e/method-c.npy" \
  "$e/method-d.npy" > /dev/null
compare score-example "$work/score-example/scores.csv"

if [ -d "$data/shrec10" ]; then
  "$bin" run "$root/experiments/thesis/table-4.1-4.2-shrec10.toml" --data-root "$data" \
    --cache "$work/cache" --out "$work/shrec10" > "$work/log" 2>&1
  compare table-4.1-4.2-shrec10 "$work/shrec10/scores.csv"
else
  echo "table-4.1-4.2-shrec10: skipped ($data/shrec10 is absent)"
fi
exit $status
