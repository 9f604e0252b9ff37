#!/usr/bin/env python3
"""Writes reports/thesis/table-5.13.md: thesis Table 5.13 (per-shape times, KLBO) beside the
timing tables of our runs (`timings.csv`, written by `shapeprint report timings RUN_DIR
--cache DIR --out reports/thesis/<stem>/`, or by every run report since `report::timings`).
Usage: python3 reports/thesis/timings.py   (run from the repo root, after the report commands)
"""
import csv, os

HERE = os.path.dirname(os.path.abspath(__file__))
THESIS = "/work/shared/thesis/spectral-signatures-thesis.txt"
RUNS = [("table-5.1-5.4-shrec10", "SHREC’10", "SHREC'10 at ~1K vertices (the thesis: ~10K)"),
        ("table-5.2-5.4-mcgill", "SHREC’11", "stand-in McGill-articulated, ~1K vertices (SHREC'11 absent)")]
COLS = [("operator+spectrum", "KBLO"), ("descriptor:hks", "HKS"), ("descriptor:sihks", "SIHKS"),
        ("descriptor:wks", "WKS"), ("descriptor:iwks", "IWKS"), ("encoding:fisher", "FV"),
        ("encoding:super-vector", "SV"), ("distance:emr per query", "EMR"),
        ("total:fisher+emr", "Total-FV"), ("total:super-vector+emr", "Total-SV")]

lines = open(THESIS, encoding="utf-8").read().split("\n")
start = next(i for i, l in enumerate(lines) if l.startswith("Table 5.13:"))
hdr_i = next(j for j in range(start, start + 5) if lines[j].startswith("Benchmark\t"))
header = lines[hdr_i].split("\t")
thesis = {}
for l in lines[hdr_i + 1:]:
    if not l.strip():
        break
    p = l.split("\t")
    thesis[p[0]] = dict(zip(header[1:], p[1:]))

md = ["# Table 5.13: per-shape computation times (KLBO)", "",
      "Thesis caption: " + lines[start].replace("**", ""), "",
      "Thesis Table 5.13, transcribed (seconds per shape; totals in seconds for the whole dataset; its "
      "`KBLO` header is the thesis's spelling):", "",
      "| Benchmark | " + " | ".join(header[1:]) + " |", "|---" * len(header) + "|"]
for b, r in thesis.items():
    md.append(f"| {b} | " + " | ".join(r[h] for h in header[1:]) + " |")
md += ["", "Ours, from each run's `timings.csv` (the KLBO row; `shapeprint report timings`, docs/experiments.md): "
       "mean wall seconds per shape on this 2-core machine, cached entries keeping the time of their first "
       "computation, runs at nice 19 beside other work. Columns as the thesis's: KLBO = curvature + matrices + "
       "300 eigenpairs; SHIFT is inside each descriptor's time (our descriptor stage applies it); Total = N × "
       "(KLBO + the four descriptors + that encoding + EMR per query), docs/experiments.md. Each cell: ours / thesis "
       "/ ratio thesis ÷ ours.", "",
       "| Benchmark (ours) | " + " | ".join(t for _, t in COLS) + " |", "|---" * (len(COLS) + 1) + "|"]
for stem, bench, what in RUNS:
    p = os.path.join(HERE, stem, "timings.csv")
    if not os.path.exists(p):
        md.append(f"| {bench}: {what} | (no timings.csv) |")
        continue
    rows = [r for r in csv.DictReader(open(p, newline="")) if r["operator.kind"] == "klbo"]
    r = rows[0]
    cells = []
    for c, t in COLS:
        o = float(r[c]) if r.get(c) else None
        th = float(thesis[bench][t].replace(",", ""))
        cells.append(f"{o:.3g} / {thesis[bench][t]} / {th / o:.1f}×" if o else f"— / {thesis[bench][t]}")
    md.append(f"| {bench}: {what}, N = {r['shapes']} | " + " | ".join(cells) + " |")
md += ["", "The thesis's meshes were ~10K vertices (SHREC'10) and its times Matlab's; ours are ~1K-vertex meshes, "
       "so the ratios mix the implementation and the mesh size and are not a speed claim (speed claims are the "
       "benchmarks, docs/eigensolver.md and docs/encodings.md). The thesis does not say whether its FV / SV times "
       "(6.03 s / 28.89 s per shape) include any dictionary work; ours are the encoding alone, with the GMM fit "
       "in timings.csv's `dictionary:gmm per fit` column (SHREC'10 KLBO: 7.65 s per fit).", ""]
open(os.path.join(HERE, "table-5.13.md"), "w", encoding="utf-8").write("\n".join(md))
print("wrote table-5.13.md")
