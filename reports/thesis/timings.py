#!/usr/bin/env python3
"""Writes reports/thesis/table-5.13.md and table-7.12.md: thesis Tables 5.13 (per-shape times,
KLBO on meshes) and 7.12 (per-shape times, MFLO on 3K-point clouds) beside the timing tables of
our runs (`timings.csv`, written by every run report since `report::timings`, or by
`shapeprint report timings RUN_DIR --cache DIR --out reports/thesis/<stem>/`).
Usage: python3 reports/thesis/timings.py   (run from anywhere, after the runs were curated)
"""
import csv, os

import thesis_text

HERE = os.path.dirname(os.path.abspath(__file__))

DESCRIPTORS = [("descriptor:hks", "HKS"), ("descriptor:sihks", "SIHKS"), ("descriptor:wks", "WKS"),
               ("descriptor:iwks", "IWKS")]
TAIL = [("encoding:fisher", "FV"), ("encoding:super-vector", "SV"), ("distance:emr per query", "EMR"),
        ("total:fisher+emr", "Total-FV"), ("total:super-vector+emr", "Total-SV")]

TABLES = [
    {
        "number": "5.13", "title": "per-shape computation times (KLBO)", "operator": "klbo",
        "runs": [("table-5.1-5.4-shrec10", "SHREC’10", "SHREC'10 at ~1K vertices (the thesis: ~10K)"),
                 ("table-5.2-5.4-mcgill", "SHREC’11",
                  "stand-in McGill-articulated, ~1K vertices (SHREC'11 absent)")],
        "cols": [("operator+spectrum", "KBLO")] + DESCRIPTORS + TAIL,
        "header_note": "its `KBLO` header is the thesis's spelling",
        "conditions": "; here from one run of experiments/thesis/run-all.sh on an idle machine (0 % steal) "
                      "with an empty cache (20 Dec, AMD EPYC), so every entry was computed and timed in that run",
        "what": "KLBO = curvature + matrices + 300 eigenpairs; SHIFT is inside each descriptor's time "
                "(our descriptor stage applies it)",
        "closing": "The thesis's meshes were ~10K vertices (SHREC'10) and its times Matlab's; ours are "
                   "~1K-vertex meshes, so the ratios mix the implementation and the mesh size and are not a "
                   "speed claim (speed claims are the benchmarks, docs/eigensolver.md and docs/encodings.md). "
                   "The thesis does not say whether its FV / SV times (6.03 s / 28.89 s per shape) include "
                   "any dictionary work; ours are the encoding alone, with the GMM fit in timings.csv's "
                   "`dictionary:gmm per fit` column (SHREC'10 KLBO: 2.81 s per fit). Earlier timings: docs/benchmarks-history.md.",
    },
    {
        "number": "7.12", "title": "per-shape computation times (MFLO, 3K-point clouds)", "operator": "mflo",
        "runs": [("table-7.12-pc-shrec10-timing", "PC-SHREC’10",
                  "SHREC'10 meshes Poisson-disk sampled to 3,000 points"),
                 ("table-7.12-pc-mcgill-timing", "PC-SHREC’11",
                  "stand-in McGill-articulated sampled to 3,000 points (SHREC'11 absent)")],
        "cols": [("operator+spectrum", "MFLO")] + DESCRIPTORS + TAIL,
        "header_note": "the thesis has no SHIFT column here",
        "conditions": "; here from timing runs of the MFLO cells alone "
                      "(experiments/thesis/table-7.12-*-timing.toml) on an idle machine (host steal < 1 %) "
                      "with an empty cache, so every entry was computed and timed in that run",
        "what": "MFLO = k-NN graph + Sinkhorn + matrices + 100 eigenpairs (the clouds' quadric-fit "
                "curvature for the shift is part of it); each descriptor's time includes its shift and "
                "log normalisation",
        "closing": "The thesis's MFLO, HKS, SIHKS, WKS and IWKS columns are the same in all three rows "
                   "(4.12, 0.02, 1.34, 0.01, 0.01): one measurement on 3K points. Ours are per dataset. "
                   "An earlier version of this table showed 11.7 s and 1.63 s in the MFLO column: besides a "
                   "loaded host, the eigensolver's search for an upper bound on λ_k stalled whenever the whole "
                   "spectrum lay far below Weyl's estimate (unit-mass clouds in large coordinates) and fell back "
                   "to computing all 3,000 eigenpairs (40 s idle for one cloud, T11; 7 of the 1,000 spectra of the five-operator PC-SHREC'10 run); fixed on 19 Dec (crates/numerics/src/spectrum/"
                   "slicing.rs, test `bound_search_descends_when_every_eigenvalue_is_below_weyl`). The idle "
                   "benchmark of MFLO + 100 eigenpairs against robust-laplacian + SciPy is `cargo bench --bench "
                   "cloud` (docs/point-clouds.md).",
    },
]

def thesis_table(number):
    caption, header, rows = thesis_text.table(number, first="Benchmark")
    return caption, header, {p[0]: dict(zip(header[1:], p[1:])) for p in rows}


for spec in TABLES:
    caption, header, thesis = thesis_table(spec["number"])
    cols = spec["cols"]
    md = [f"# Table {spec['number']}: {spec['title']}", "",
          "Thesis caption: " + caption.replace("**", ""), "",
          f"Thesis Table {spec['number']}, transcribed (seconds per shape; totals in seconds for the whole "
          f"dataset; {spec['header_note']}):", "",
          "| Benchmark | " + " | ".join(header[1:]) + " |", "|---" * len(header) + "|"]
    for b, r in thesis.items():
        md.append(f"| {b} | " + " | ".join(r[h] for h in header[1:]) + " |")
    md += ["", f"Ours, from each run's `timings.csv` (the {spec['operator'].upper()} row; `shapeprint report "
           "timings`, docs/experiments.md): mean wall seconds per shape on this 2-core machine, cached entries "
           "keeping the time of their first computation" + spec["conditions"] + ". Columns as the thesis's: " + spec["what"] +
           "; Total = N × (operator + the four descriptors + that encoding + EMR per query), "
           "docs/experiments.md. Each cell: ours / thesis / ratio thesis ÷ ours.", "",
           "| Benchmark (ours) | " + " | ".join(t for _, t in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for stem, bench, what in spec["runs"]:
        p = os.path.join(HERE, stem, "timings.csv")
        if not os.path.exists(p):
            md.append(f"| {bench}: {what} | (no timings.csv: run not curated yet) |")
            continue
        rows = [r for r in csv.DictReader(open(p, newline="")) if r["operator.kind"] == spec["operator"]]
        if not rows:
            md.append(f"| {bench}: {what} | (no {spec['operator']} row in timings.csv) |")
            continue
        r = rows[0]
        cells = []
        for c, t in cols:
            o = float(r[c]) if r.get(c) else None
            th = float(thesis[bench][t].replace(",", ""))
            cells.append(f"{o:.3g} / {thesis[bench][t]} / {th / o:.1f}×" if o else f"— / {thesis[bench][t]}")
        md.append(f"| {bench}: {what}, N = {r['shapes']} | " + " | ".join(cells) + " |")
    md += ["", spec["closing"], ""]
    out = os.path.join(HERE, f"table-{spec['number']}.md")
    open(out, "w", encoding="utf-8").write("\n".join(md))
    print("wrote", os.path.relpath(out))
