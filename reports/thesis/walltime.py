#!/usr/bin/env python3
"""Total compute time of the thesis set ("total wall time of the whole set on 2 cores").

When the set runs in pieces, reusing cached stages, no single run's clock
measures it. Every run's manifest.json records, for each cache entry it used, the seconds of
the entry's first computation (`entries`: per-shape stages; `dataset_entries`: dictionaries,
distances, scores, in manifests written since the timing tables landed). This script
de-duplicates the entries of all runs by cache key (the LBO spectra of Tables 4.1 and 5.1 are
one entry), sums their seconds per stage, and divides by the thread count (2): items are
timed inside one of the 2 workers while the other runs, so item seconds / 2 approximates the
wall time. For older manifests without `dataset_entries`, the wall seconds of their
dataset-level stages (stages[] with computed > 0) are added as they are. Figures and the
convergence tables are timed separately (their commands print no manifest).

Usage: python3 reports/thesis/walltime.py [RUN_ROOT]
  (default: reports/thesis, whose curated <stem>/ folders keep each run's manifest.json;
  $THESIS_OUT, the folder of raw runs, can be given as RUN_ROOT too)
"""
import collections, json, os, sys

root = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
THREADS = 2
runs = sorted(d for d in os.listdir(root) if os.path.exists(os.path.join(root, d, "manifest.json")))
seen = {}
dataset = collections.defaultdict(float)
observed = {}
for r in runs:
    m = json.load(open(os.path.join(root, r, "manifest.json")))
    observed[r] = sum(s["seconds"] for s in m["stages"])
    for e in m.get("entries", []):
        seen.setdefault(e["key"], (e["stage"], e["seconds"]))
    if "dataset_entries" in m:
        for e in m["dataset_entries"]:
            seen.setdefault(e["key"], (e["stage"], e["seconds"]))
    else:
        for s in m["stages"]:
            if s["stage"] in ("dictionary", "distance", "score") and s["computed"] > 0:
                dataset[s["stage"]] += s["seconds"]

per_stage = collections.defaultdict(float)
for stage, secs in seen.values():
    per_stage[stage] += secs
order = ["load", "operator", "spectrum", "descriptor", "dictionary", "encoding", "distance", "score"]
print(f"runs: {len(runs)} ({', '.join(runs)})")
print(f"distinct cache entries: {len(seen)}")
print("| stage | item seconds (distinct entries) | ÷ 2 threads | + wall of old manifests' dataset stages | estimate s |")
print("|---|---:|---:|---:|---:|")
total = 0.0
for st in order:
    est = per_stage[st] / THREADS + dataset[st]
    total += est
    print(f"| {st} | {per_stage[st]:.0f} | {per_stage[st] / THREADS:.0f} | {dataset[st]:.0f} | {est:.0f} |")
print(f"| **total** | | | | **{total:.0f}** ({total / 3600:.2f} h) |")
print()
print("observed stage wall seconds of each run's last invocation (cached stages ≈ 0):")
for r in runs:
    print(f"  {r}: {observed[r]:.0f} s")
