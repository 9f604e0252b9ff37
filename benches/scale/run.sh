#!/usr/bin/env bash
# The scale benchmark: generate the built-in creatures for several seeds into one
# dataset, run benches/scale/scale.toml on it from an empty cache, and print wall time,
# peak resident memory and the cache's bytes per vertex (per stage and in all).
#
#   benches/scale/run.sh WORK_DIR [SEEDS...]
#
# WORK_DIR receives the dataset (scale-data/), the cache, the report and summary.md.
# SEEDS default to 1..9 (9 × 48 = 432 shapes). Environment: SHAPEPRINT (the binary,
# default target/release/shapeprint), RESOLUTION (46), MIN_EDGE (0: keep every edge of
# the polygonisation, ~21K vertices per shape on average at 46), JOBS (all cores).
# Needs GNU time (/usr/bin/time).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
work="${1:?usage: benches/scale/run.sh WORK_DIR [SEEDS...]}"
shift
seeds=("$@")
[ ${#seeds[@]} -gt 0 ] || seeds=(1 2 3 4 5 6 7 8 9)
bin="${SHAPEPRINT:-$here/../../target/release/shapeprint}"
res="${RESOLUTION:-46}"
min_edge="${MIN_EDGE:-0}"
jobs=()
[ -n "${JOBS:-}" ] && jobs=(--jobs "$JOBS")
data="$work/scale-data"
mkdir -p "$work/gen"

if [ ! -f "$data/classes.csv" ]; then
  rm -rf "$data.partial"
  mkdir -p "$data.partial"
  echo "file,class,pose" > "$data.partial/classes.csv"
  for s in "${seeds[@]}"; do
    g="$work/gen/s$s"
    [ -f "$g/names.txt" ] ||
      "$bin" dataset builtin --seed "$s" --resolution "$res" --min-edge "$min_edge" --out "$g"
    i=0
    while read -r name; do
      f=$(printf '%02d.off' "$i")
      cp "$g/$f" "$data.partial/s$s-$f"
      pose="${name##*-}"
      echo "s$s-$f,${name%-i*},$pose" >> "$data.partial/classes.csv"
      i=$((i + 1))
    done < "$g/names.txt"
  done
  mv "$data.partial" "$data"
fi

shapes=$(ls "$data"/*.off | wc -l)
vertices=$(awk 'FNR == 2 { s += $1 } END { print s }' "$data"/*.off)
rm -rf "$work/cache" "$work/report"
echo "running $shapes shapes ($vertices vertices) from an empty cache; progress: tail -f $work/run.log" >&2
/usr/bin/time -v -o "$work/time.txt" \
  "$bin" run "$here/scale.toml" --data-root "$work" --cache "$work/cache" \
  --out "$work/report" "${jobs[@]}" 2> "$work/run.log"
wall=$(awk -F': ' '/Elapsed \(wall clock\)/ { print $2 }' "$work/time.txt")
rss_kb=$(awk -F': ' '/Maximum resident set size/ { print $2 }' "$work/time.txt")

{
  echo "# Scale benchmark"
  echo
  echo "$shapes shapes, $vertices vertices (seeds ${seeds[*]}, resolution $res, min_edge $min_edge);"
  echo "$(nproc) cores ($(awk -F': ' '/model name/ { print $2; exit }' /proc/cpuinfo));"
  echo "wall time $wall, peak RSS $((rss_kb / 1024)) MiB."
  echo
  echo "| stage | bytes | bytes per vertex |"
  echo "|---|---|---|"
  total=0
  for d in "$work/cache"/*/; do
    b=$(du -sb "$d" | cut -f1)
    total=$((total + b))
    echo "| $(basename "$d") | $b | $(awk -v b="$b" -v v="$vertices" 'BEGIN { printf "%.1f", b / v }') |"
  done
  echo "| all | $total | $(awk -v b="$total" -v v="$vertices" 'BEGIN { printf "%.1f", b / v }') |"
  echo
  echo "Stages (from the run's log):"
  echo
  echo '```'
  grep -E '^ *[a-z]+: [0-9]+ total' "$work/run.log" || true
  echo '```'
} > "$work/summary.md"
cat "$work/summary.md"
