#!/usr/bin/env python3
"""Repeat the point-cloud benchmark (benches/cloud/main.rs) and summarise the runs.

Usage (from the crate root):

    python3 benches/cloud/batch.py --runs 12 [--target 3] [--csv FILE] -- \
        --mesh ../shared/data/shrec10/T0.off --repeats 5

Everything after `--` is passed to `cargo bench --bench cloud --`. Runs alternate the
peer's BLAS mode (odd runs one thread, even runs `--peer-blas-threads`), so neither mode
gets only the machine's fast or slow minutes. One run already times both sides one after
the other on the same points (each the median of `--repeats`); on a VM whose speed
drifts by 1.5-2x over minutes a single run says little, so this prints, per size:

- our total and the peer's total over the runs (min, median, max),
- the per-run ratio peer/ours (min, median, max) and how many runs reach `--target`,
- like-for-like ratios of the two sides' distributions: median over median and best
  over best, and the stricter peer's best over our median.

Writes every run's row to `--csv` if given (run, blas, n, ours_build, ours_eigen,
ours_total, peer_build, peer_eigsh, peer_total, ratio). Timing only: the deterministic
work counts are in each run's own output.
"""

import argparse
import csv
import statistics
import subprocess
import sys


def parse_rows(text):
    """The bench's Markdown rows: | n | build | eigen | total | pbuild | eigsh | ptotal | r× |"""
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 8 or not cells[0].isdigit():
            continue
        try:
            vals = [float(c.rstrip("×")) for c in cells[1:]]
        except ValueError:
            continue  # the peer failed: "—" cells
        rows.append((int(cells[0]), *vals))
    return rows


def summary(xs):
    return f"{min(xs):.3f} – {statistics.median(xs):.3f} – {max(xs):.3f}"


def main():
    argv = sys.argv[1:]
    passthrough = []
    if "--" in argv:
        i = argv.index("--")
        argv, passthrough = argv[:i], argv[i + 1:]
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10, help="number of bench runs (default 10)")
    ap.add_argument("--target", type=float, default=3.0, help="ratio to count runs against")
    ap.add_argument("--csv", help="write every run's rows here")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")

    all_rows = []
    for run in range(1, args.runs + 1):
        blas = "default" if run % 2 == 0 else "1"
        cmd = ["cargo", "bench", "--bench", "cloud", "--", *passthrough]
        if blas == "default":
            cmd.append("--peer-blas-threads")
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            sys.exit(f"run {run} failed ({' '.join(cmd)}):\n{out.stderr[-2000:]}")
        rows = parse_rows(out.stdout)
        if not rows:
            sys.exit(f"run {run}: no result rows in the bench's output:\n{out.stdout}")
        for r in rows:
            all_rows.append((run, blas, *r))
            print(f"run {run:2} (peer BLAS {blas:7}) n = {r[0]:6}: ours {r[3]:.3f} s, "
                  f"peer {r[6]:.3f} s, {r[7]:.2f}×", flush=True)

    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["run", "blas", "n", "ours_build", "ours_eigen", "ours_total",
                        "peer_build", "peer_eigsh", "peer_total", "ratio"])
            w.writerows(all_rows)

    print()
    print(f"| n | runs | ours total s (min – median – max) | peer total s (min – median – max) "
          f"| per-run ratio (min – median – max) | runs ≥ {args.target:g}× "
          f"| median/median | best/best | peer best / our median |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in sorted({r[2] for r in all_rows}):
        rs = [r for r in all_rows if r[2] == n]
        ours = [r[5] for r in rs]
        peer = [r[8] for r in rs]
        ratio = [r[9] for r in rs]
        hit = sum(x >= args.target for x in ratio)
        print(f"| {n} | {len(rs)} | {summary(ours)} | {summary(peer)} | {summary(ratio)} "
              f"| {hit} of {len(rs)} "
              f"| {statistics.median(peer) / statistics.median(ours):.2f}× "
              f"| {min(peer) / min(ours):.2f}× "
              f"| {min(peer) / statistics.median(ours):.2f}× |")


if __name__ == "__main__":
    main()
