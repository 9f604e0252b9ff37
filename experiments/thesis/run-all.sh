#!/usr/bin/env bash
# Rerun every thesis experiment: each experiments/thesis/*.toml through
# `shapeprint run` (cached stages are reused), skipping the files whose data is absent
# (`shapeprint validate` exit status 3), then the Laplacian convergence tables 7.1-7.3
# (`shapeprint convergence`, not a TOML pipeline), Figures 3.3, 4.3/4.4, 5.2/5.3, 7.8/7.9
# (`shapeprint figure`), then Table 6.1 if the PRoNTo runs are present. Reports: reports/thesis/<stem>/.
#
# Usage: experiments/thesis/run-all.sh [--dry-run] [--data-root DIR] [--jobs N]
#                                      [--cache DIR] [--out DIR] [--bin PATH]
#   --dry-run    only validate every file (and say what would run); compute nothing
#   --data-root  folder holding shrec10/, mcgill/, faust-5k/, ... (default:
#                $SHAPEPRINT_DATA, else ../shared/data relative to the repository)
#   --jobs       worker threads per run (default: shapeprint's, the number of cores)
#   --cache      cache directory (default: $SHAPEPRINT_CACHE, else ./cache)
#   --out        report root (default: reports/thesis)
#   --bin        the shapeprint binary (default: $SHAPEPRINT_BIN, else target/release/
#                shapeprint if built, else `shapeprint` on PATH)
# Exit status: 0 if every runnable experiment ran (or validated) cleanly, 1 otherwise.
set -u

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"

dry_run=0
data_root="${SHAPEPRINT_DATA:-$repo/../shared/data}"
jobs=""
cache=""
out_root="$repo/reports/thesis"
bin="${SHAPEPRINT_BIN:-}"

while [ $# -gt 0 ]; do
    case "$1" in
        --dry-run) dry_run=1 ;;
        --data-root) data_root="$2"; shift ;;
        --jobs) jobs="$2"; shift ;;
        --cache) cache="$2"; shift ;;
        --out) out_root="$2"; shift ;;
        --bin) bin="$2"; shift ;;
        -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
        *) echo "run-all.sh: unknown argument: $1" >&2; exit 2 ;;
    esac
    shift
done

if [ -z "$bin" ]; then
    if [ -x "$repo/target/release/shapeprint" ]; then
        bin="$repo/target/release/shapeprint"
    else
        bin="shapeprint"
    fi
fi
if ! command -v "$bin" >/dev/null 2>&1; then
    echo "run-all.sh: no shapeprint binary ($bin); build it (cargo build --release) or pass --bin" >&2
    exit 2
fi

run_opts=()
[ -n "$jobs" ] && run_opts+=(--jobs "$jobs")
[ -n "$cache" ] && run_opts+=(--cache "$cache")

ran=(); skipped=(); failed=()
start_all=$(date +%s)

for file in "$here"/*.toml; do
    stem="$(basename "$file" .toml)"
    "$bin" validate "$file" --data-root "$data_root"
    status=$?
    case $status in
        0) ;;
        3) skipped+=("$stem (dataset absent)"); continue ;;
        *) failed+=("$stem (invalid, validate exit $status)"); continue ;;
    esac
    if [ $dry_run -eq 1 ]; then
        ran+=("$stem (would run)")
        continue
    fi
    t0=$(date +%s)
    if "$bin" run "$file" --data-root "$data_root" --out "$out_root/$stem" "${run_opts[@]}"; then
        ran+=("$stem ($(( $(date +%s) - t0 )) s)")
    else
        failed+=("$stem (run failed, see $out_root/$stem/failures.csv)")
    fi
done

# Tables 7.1-7.3: eigenfunction errors on the rectangle, the sphere and the icosahedron.
for shape in rectangle sphere icosahedron; do
    stem="convergence-$shape"
    if [ $dry_run -eq 1 ]; then
        ran+=("$stem (would run: $bin convergence $shape --out $out_root/$stem)")
        continue
    fi
    t0=$(date +%s)
    if "$bin" convergence "$shape" --out "$out_root/$stem"; then
        ran+=("$stem ($(( $(date +%s) - t0 )) s)")
    else
        failed+=("$stem (convergence failed)")
    fi
done

# Figure 3.3 (same-class eigenvalue differences of SHREC'10's ants under eight scalings)
# and the GMM fit residuals of five descriptor columns of the first model (T0): Figures
# 4.3/4.4 with the LBO, 5.2/5.3 with the KLBO, 7.8/7.9 with the MFLO on PC-SHREC'10's
# first model (T0 Poisson-disk sampled to 3000 points, seed 0, by `shapeprint sample`;
# the cloud is kept beside the figure as T0-3000.off). `shapeprint figure`, not a TOML
# pipeline (docs/figures.md).
s10="$data_root/shrec10"
if [ -f "$s10/test.cla" ] && [ -f "$s10/T0.off" ]; then
    for fig in fig-3.3 fig-4.3-4.4 fig-5.2-5.3 fig-7.8-7.9; do
        pre=()
        case $fig in
            fig-3.3)
                args=(eigen-scaling --data "$s10" --classes "$s10/test.cla" --class ants) ;;
            fig-4.3-4.4)
                args=(gmm-residuals --shape "$s10/T0.off" --operator lbo --descriptor all) ;;
            fig-5.2-5.3)
                args=(gmm-residuals --shape "$s10/T0.off" --operator klbo --descriptor all) ;;
            fig-7.8-7.9)
                cloud="$out_root/$fig/T0-3000.off"
                pre=(sample "$s10/T0.off" --points 3000 --seed 0 --out "$cloud")
                args=(gmm-residuals --shape "$cloud" --operator mflo --descriptor all) ;;
        esac
        if [ $dry_run -eq 1 ]; then
            first=""
            [ ${#pre[@]} -gt 0 ] && first="$bin ${pre[*]} && "
            ran+=("$fig (would run: $first$bin figure ${args[*]} --out $out_root/$fig)")
            continue
        fi
        t0=$(date +%s)
        if [ ${#pre[@]} -gt 0 ]; then
            if ! { mkdir -p "$out_root/$fig" && "$bin" "${pre[@]}"; }; then
                failed+=("$fig (${pre[0]} failed)")
                continue
            fi
        fi
        if "$bin" figure "${args[@]}" --out "$out_root/$fig"; then
            ran+=("$fig ($(( $(date +%s) - t0 )) s)")
        else
            failed+=("$fig (figure failed)")
        fi
    done
else
    skipped+=("fig-3.3, fig-4.3-4.4, fig-5.2-5.3, fig-7.8-7.9 (need $s10/test.cla and $s10/T0.off)")
fi

# Table 6.1 / Figures 6.5-6.10: the SHREC'17 PRoNTo participants' matrices, scored by
# `shapeprint score`. Expected layout (not on this machine): <data root>/pronto-runs/
# with classes.cla and one matrix per run in runs/ (the file stem names the run).
pr="$data_root/pronto-runs"
if [ -f "$pr/classes.cla" ] && [ -d "$pr/runs" ]; then
    if [ $dry_run -eq 1 ]; then
        ran+=("table-6.1-pronto-runs (would run)")
    elif "$bin" score --classes "$pr/classes.cla" --title "Thesis Table 6.1: PRoNTo runs" \
            --out "$out_root/table-6.1-pronto-runs" "$pr"/runs/*; then
        ran+=("table-6.1-pronto-runs")
    else
        failed+=("table-6.1-pronto-runs (score failed)")
    fi
else
    skipped+=("table-6.1-pronto-runs (needs $pr/classes.cla and $pr/runs/)")
fi

echo
echo "== thesis experiments: data root $data_root, reports under $out_root"
label="ran:    "; [ $dry_run -eq 1 ] && label="valid:  "
for x in "${ran[@]}"; do echo "  $label $x"; done
for x in "${skipped[@]}"; do echo "  skipped: $x"; done
for x in "${failed[@]}"; do echo "  FAILED:  $x"; done
echo "  total wall time: $(( $(date +%s) - start_all )) s"
[ ${#failed[@]} -eq 0 ]
