#!/usr/bin/env python3
"""Writes reports/thesis/<stem>.md from $THESIS_OUT/<stem>/ and the thesis text.

$THESIS_OUT is the folder holding the raw experiment outputs, one <stem>/ per experiment
(default: thesis-out/ under the repository root). $THESIS is the thesis text (default:
../shared/thesis/spectral-signatures-thesis.txt beside the repository root).

Thesis tables are parsed from the thesis text (the tab-separated rows under each
caption); our values from scores.csv / compare-*.csv; the control from summary.md.
Usage: python3 reports/thesis/curate.py STEM [STEM ...]   (run from the repo root)
"""
import csv, math, os, re, shutil, sys, glob

import thesis_text

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
OUT = os.environ.get("THESIS_OUT", os.path.join(ROOT, "thesis-out"))
SCORES = ["NN", "FT", "ST", "E", "DCG", "mAP"]
METHODS = ["FV-HKS", "FV-SIHKS", "FV-WKS", "FV-IWKS", "SV-HKS", "SV-SIHKS", "SV-WKS", "SV-IWKS"]


def thesis_table(num):
    """Rows {method: [values as strings]} and header of thesis table `num`."""
    caption, header, rows = thesis_text.table(num)
    return header[1:], {r[0]: r[1:] for r in rows}, caption


def method(row):
    enc = {"fisher": "FV", "super-vector": "SV"}[row["encoding.kind"]]
    return f"{enc}-{row['descriptor.kind'].upper()}"


def pct(s):
    return float(s.rstrip("%"))


def fmt_d(x, nd=4):
    return f"{x:+.{nd}f}"


def spearman(a, b):
    def ranks(v):
        order = sorted(range(len(v)), key=lambda i: v[i])
        r = [0.0] * len(v)
        i = 0
        while i < len(v):
            j = i
            while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
                j += 1
            for k in range(i, j + 1):
                r[order[k]] = (i + j) / 2 + 1
            i = j + 1
        return r
    ra, rb = ranks(a), ranks(b)
    ma, mb = sum(ra) / len(ra), sum(rb) / len(rb)
    num = sum((x - ma) * (y - mb) for x, y in zip(ra, rb))
    den = math.sqrt(sum((x - ma) ** 2 for x in ra) * sum((y - mb) ** 2 for y in rb))
    return num / den


def lab(x, pos, neg):
    return pos if x > 0 else neg if x < 0 else "tie"


def best(d):
    m = max(d.values())
    return [k for k, v in d.items() if v == m], m


# ---------------------------------------------------------------------------
EXPERIMENTS = {
    "table-4.1-4.2-shrec10": dict(
        tables=[("4.1", {"distance.kind": "pca-euclidean"}), ("4.2", {"distance.kind": "emr"})],
        compare=("4.7", "SHREC'10", "compare-distance_kind-DCG.csv", "distance.kind", "pca-euclidean", "emr",
                 "EMR over PCA-50 + Euclidean"),
        about=(
            "Regenerates thesis Tables 4.1 (LBO, PCA-50 + Euclidean) and 4.2 (LBO, Efficient Manifold Ranking) "
            "on SHREC'10, and the SHREC'10 column of Table 4.7 (relative DCG change of EMR over Euclidean). "
            "Data: `shrec10/`, the 200 SHREC'10 models (10 classes × 20) as downsampled to ~1K vertices by "
            "Kuang et al. (shrec10/SOURCE.txt); the thesis used the original ~10K-vertex meshes "
            "(experiments/thesis/table-4.1-4.2-shrec10.toml header). Parameters (thesis 4.2.1, 4.2.2, 4.4.2): "
            "LBO with k = 300 eigenpairs; HKS and SI-HKS with 100 times (SI-HKS: first 15 DFT moduli); WKS 100 "
            "energies, variance 6; IWKS 100 energies, variance 5; curvature shift m = 0.3 on every descriptor; "
            "Fisher Vector (FV) and Super Vector (SV) with power + L2 normalisation on a GMM of K = 38 components "
            "trained on the first 29 models (the same as the thesis: SHREC'10's order is shuffled); Euclidean "
            "distance after PCA to 50 dimensions, or EMR with our defaults for anchors, neighbours and alpha "
            "(not given by the thesis; docs/encodings.md). 16 cells = 4 descriptors × 2 encodings × 2 distances.")),
    "table-4.3-4.4-mcgill": dict(standin="SHREC'11 (600 meshes, 30 classes)",
        tables=[("4.3", {"distance.kind": "pca-euclidean"}), ("4.4", {"distance.kind": "emr"})],
        compare=("4.7", "SHREC'11", "compare-distance_kind-DCG.csv", "distance.kind", "pca-euclidean", "emr",
                 "EMR over PCA-50 + Euclidean"),
        about=(
            "Stand-in for thesis Tables 4.3 (LBO, PCA-50 + Euclidean) and 4.4 (LBO, EMR) and the SHREC'11 column "
            "of Table 4.7. SHREC'11 (600 meshes, 30 classes × 20) is not on this machine; we use the articulated "
            "part of the McGill 3D Shape Benchmark (`mcgill/`, 255 meshes b0..b254, 10 classes of 20–31, ~1K "
            "vertices), from which SHREC'11 takes part of its models (thesis Table 2.1). It has fewer, coarser "
            "shapes and a third of SHREC'11's classes, and SHREC'10 is a subset of McGill-articulated "
            "(mcgill/SOURCE.txt), so this is not an independent second benchmark "
            "(experiments/thesis/table-4.3-4.4-mcgill.toml header). Parameters: as Tables 4.1/4.2 with SHREC'11's "
            "per-dataset values (thesis 4.2.1): IWKS variance 2.5, curvature shift m = 0.5; k = 300; GMM K = 38. "
            "Deviation: the GMM is trained on 29 models spread evenly over the item order "
            "(index floor(i · 255 / 29)), not on the first 29 (which are all ants). 16 cells.")),
    "table-5.1-5.4-shrec10": dict(
        tables=[("5.1", {"operator.kind": "klbo"}), ("4.2", {"operator.kind": "lbo"})],
        compare=("5.4", "SHREC'10", "compare-operator_kind-DCG.csv", "operator.kind", "lbo", "klbo",
                 "KLBO over LBO, EMR"),
        about=(
            "Regenerates thesis Table 5.1 (KLBO, EMR, SHREC'10) and the SHREC'10 column of Table 5.4 (relative "
            "DCG change of the KLBO over the LBO, both with EMR); its LBO cells are Table 4.2 again (the same "
            "cache entries as table-4.1-4.2-shrec10). Table 5.13 (timings) is not curated here. Data: `shrec10/` "
            "(SHREC'10 downsampled to ~1K vertices; the thesis used ~10K-vertex meshes). Parameters: as chapter 4 "
            "(k = 300; HKS/SI-HKS 100 times, 15 frequencies; WKS variance 6; IWKS variance 5; shift m = 0.3; FV and "
            "SV with power + L2; GMM K = 38 on the first 29 models), spectra from the KLBO (thesis 5.1, eq. 5.17, "
            "epsilon = 1e-8) and the LBO; distance EMR (our defaults). 16 cells = 2 operators × 4 descriptors × 2 "
            "encodings.")),
    "table-5.2-5.4-mcgill": dict(standin="SHREC'11 (600 meshes, 30 classes)",
        tables=[("5.2", {"operator.kind": "klbo"}), ("4.4", {"operator.kind": "lbo"})],
        compare=("5.4", "SHREC'11", "compare-operator_kind-DCG.csv", "operator.kind", "lbo", "klbo",
                 "KLBO over LBO, EMR"),
        about=(
            "Stand-in for thesis Table 5.2 (KLBO, EMR, SHREC'11) and the SHREC'11 column of Table 5.4, on "
            "McGill-articulated (255 meshes, 10 classes of 20–31, ~1K vertices; SHREC'11 is absent; SHREC'10 is a "
            "subset of it). Parameters as table-4.3-4.4-mcgill (IWKS variance 2.5, shift m = 0.5, GMM K = 38 on 29 "
            "models spread over the item order), spectra from the KLBO and the LBO, distance EMR. 16 cells.")),
}


EXPERIMENTS["table-5.8-5.9-faust"] = dict(
    standin="SHREC'14 Synthetic (Table 5.8: 300 meshes, 15 classes × 20) and SHREC'14 Real (Table 5.9: 400 meshes, 10 classes × 40)",
    tables=[("5.8", {"operator.kind": "klbo"}), ("5.9", {"operator.kind": "klbo"})],
    compare=None,
    about=(
        "Stand-in for thesis Tables 5.8 (KLBO, EMR, SHREC'14 Synthetic) and 5.9 (KLBO, EMR, SHREC'14 Real), which are "
        "not here: FAUST-5k (`faust-5k/vtx_5k`, 100 meshes of ~5K vertices, 10 subjects × 10 poses, each remeshed "
        "independently). Like SHREC'14 every class is a human body and the classes are the subjects; unlike it there "
        "are 10 classes of 10 (SHREC'14 Synthetic 15 × 20, Real 10 × 40), the bodies are clean registered surfaces, and "
        "the class file faust_subjects_DERIVED.cla (subject = model id div 10) was derived during staging "
        "(experiments/thesis/table-5.8-5.9-faust.toml header, faust-5k/SOURCE.txt). Our 8 cells are compared with "
        "both thesis tables. Parameters: KLBO, k = 300, chapter 4's descriptor settings; IWKS variance 5 and shift "
        "m = 0.3 are SHREC'10's (the thesis gives none for SHREC'14); FV and SV on a GMM of K = 38 trained on 29 "
        "models spread over the item order (index floor(i · 100 / 29), not the thesis's first 29: FAUST is ordered "
        "by subject); EMR with our defaults. 8 cells = 4 descriptors × 2 encodings."))


OPS_710 = [("pcdl", "PCDL-15 (E)"), ("gl", "GL-15 (E)"), ("wgl", "WGL-15 (E)"), ("pbmht", "PBMHT (E)"),
           ("mflo", "MFLO-15 (E)")]


def thesis_7_10():
    """Table 7.10 as {benchmark: {method: {operator column: E as string}}} and its caption."""
    caption, header, rows = thesis_text.table("7.10", first="Benchmark")
    header = header[2:]
    out, bench = {}, None
    for parts in rows:
        bench = parts[0].strip() or bench
        d = parts[1].strip()
        m = d[:2] + "-" + d[2:]
        out.setdefault(bench, {})[m] = dict(zip(header, parts[2:]))
    return out, caption


def table_7_10(md, rows, bench, standin):
    """Appends the Table 7.10 block (E of each operator) for `bench`; returns the agreement lines."""
    t710, caption = thesis_7_10()
    th = t710[bench]
    ours = {op: sel(rows, {"operator.kind": op}) for op, _ in OPS_710}
    md += [f"## Table 7.10 ({bench} rows: E by Laplace operator)", "",
           f"Thesis caption: {caption.replace('**', '')}", "",
           f"Thesis Table 7.10, {bench} rows, transcribed from the thesis text (E):", "",
           "| Method | " + " | ".join(c for _, c in OPS_710) + " |", "|---" * (len(OPS_710) + 1) + "|"]
    for m in METHODS:
        md.append(f"| {m} | " + " | ".join(th[m][c] for _, c in OPS_710) + " |")
    md += ["", "Ours (E of the cell with that operator.kind; scores.csv): ours / thesis / difference.", "",
           "| Method | " + " | ".join(c for _, c in OPS_710) + " |", "|---" * (len(OPS_710) + 1) + "|"]
    for m in METHODS:
        cells = []
        for op, c in OPS_710:
            o, t = float(ours[op][m]["E"]), float(th[m][c])
            cells.append(f"{ours[op][m]['E']} / {th[m][c]} / {fmt_d(o - t)}")
        md.append(f"| {m} | " + " | ".join(cells) + " |")
    mo = {op: sum(float(ours[op][m]["E"]) for m in METHODS) / 8 for op, _ in OPS_710}
    mt = {op: sum(float(th[m][c]) for m in METHODS) / 8 for op, c in OPS_710}
    md += ["", "Mean E over the 8 methods, ours / thesis: " + ", ".join(
        f"{c.split(' ')[0]} {mo[op]:.4f} / {mt[op]:.4f}" for op, c in OPS_710) + ".", ""]
    name = {op: c.split(" ")[0] for op, c in OPS_710}
    order_o = sorted(mo, key=lambda op: -mo[op])
    order_t = sorted(mt, key=lambda op: -mt[op])
    lines = [f"- **Table 7.10, operators ranked by mean E.** Ours: {' > '.join(name[o] for o in order_o)}; thesis "
             f"({bench}): {' > '.join(name[o] for o in order_t)}. Spearman rank correlation of the 5 operators' mean E: "
             f"{spearman([mo[o] for o, _ in OPS_710], [mt[o] for o, _ in OPS_710]):+.2f}."]
    det = []
    for op, _ in OPS_710:
        if op == "mflo":
            continue
        wo = sum(float(ours["mflo"][m]["E"]) > float(ours[op][m]["E"]) for m in METHODS)
        wt = sum(float(th[m]["MFLO-15 (E)"]) > float(th[m][dict(OPS_710)[op]]) for m in METHODS)
        same = sum((float(ours["mflo"][m]["E"]) > float(ours[op][m]["E"])) ==
                   (float(th[m]["MFLO-15 (E)"]) > float(th[m][dict(OPS_710)[op]])) for m in METHODS)
        det.append(f"{name[op]}: ours {wo} of 8, thesis {wt} of 8 (same winner in {same} of 8)")
    lines.append("- **Table 7.10, MFLO-15 against each other operator** (methods where MFLO's E is higher): "
                 + "; ".join(det) + ".")
    bo = {m: max(OPS_710, key=lambda oc: float(ours[oc[0]][m]["E"]))[0] for m in METHODS}
    bt = {m: max(OPS_710, key=lambda oc: float(th[m][oc[1]]))[0] for m in METHODS}
    lines.append("- **Table 7.10, best operator per method** (E), ours / thesis: " + "; ".join(
        f"{m} {name[bo[m]]} / {name[bt[m]]}" for m in METHODS) + f". Same in {sum(bo[m] == bt[m] for m in METHODS)} of 8.")
    if standin:
        lines.append(f"- Table 7.10's {bench} rows are for {standin}; ours for the stand-in above.")
    return lines


EXPERIMENTS["table-7.7-7.10-pc-shrec10"] = dict(
    tables=[("7.7", {"operator.kind": "mflo"})],
    compare=None, operators_710="PC-SHREC'10",
    compare_note="Table 7.12 (per-shape timings of this run's MFLO row) is in [table-7.12.md](table-7.12.md), made by `timings.py` from this run's `timings.csv`.",
    about=(
        "Regenerates thesis Table 7.7 (PC-SHREC'10, MFLO-15, EMR) and the PC-SHREC'10 rows of Table 7.10 (E of the "
        "five point-cloud Laplacians: PCDLaplace, GL, WGL, PB-MHT, MFLO, all with 15 neighbours). Data: the 200 "
        "`shrec10/` meshes (SHREC'10 downsampled to ~1K vertices) Poisson-disk sampled to 3000 points each "
        "(seeded per shape, no rotation); the thesis sampled the original ~10K-vertex meshes to ~3K points "
        "(section 7.4.3), so our clouds come from coarser surfaces. Parameters: 100 eigenpairs (section 7.5); "
        "HKS / SI-HKS 100 times (SI-HKS: 15 frequencies), WKS 100 energies variance 6, IWKS variance 5; log "
        "normalisation of every descriptor but the SI-HKS (section 7.3), read as ln(x + 1e-12), the same map for "
        "every shape (docs/descriptors.md; the earlier per-shape min/max reading cost 0.04–0.22 mAP in "
        "these MFLO cells, docs/point-clouds.md); curvature shift m = 0.3 from the clouds' quadric-fit curvature, its normals "
        "oriented with the tangency term and turned outward by the flux rule (docs/point-clouds.md); FV and SV on a GMM of K = 38 trained on the first "
        "29 models; EMR with our defaults. "
        "40 cells = 5 operators × 4 descriptors × 2 encodings (experiments/thesis/table-7.7-7.10-pc-shrec10.toml)."))

EXPERIMENTS["table-7.8-7.10-pc-mcgill"] = dict(standin="PC-SHREC'11 (SHREC'11's 600 meshes sampled to ~3K points, 30 classes)",
    tables=[("7.8", {"operator.kind": "mflo"})],
    compare=None, operators_710="PC-SHREC'11",
    compare_note="Table 7.12 (per-shape timings of this run's MFLO row) is in [table-7.12.md](table-7.12.md), made by `timings.py` from this run's `timings.csv`.",
    about=(
        "Stand-in for thesis Table 7.8 (PC-SHREC'11, MFLO-15, EMR) and the PC-SHREC'11 rows of Table 7.10. "
        "SHREC'11 is not here; we sample the articulated McGill meshes (`mcgill/`, 255 meshes, 10 classes of 20–31, "
        "~1K vertices; SHREC'10 is a subset of them) to 3000 points each. Parameters as table-7.7-7.10-pc-shrec10 "
        "with SHREC'11's per-dataset values (IWKS variance 2.5, shift m = 0.5) and the GMM trained on 29 models "
        "spread evenly over the item order (index floor(i · 255 / 29); the first 29 are all ants). 40 cells."))

EXPERIMENTS["table-7.4-7.6-faust"] = dict(
    standin="PRoNTo 4K / 10K (100 scanned point clouds of 10 toys × 10 poses, randomly rotated; chapter 6)",
    tables=[("7.4", {"dataset": "faust-4k"}),
            ("7.5", {"dataset": "faust-10k", "operator.mflo.neighbours": "15"}),
            ("7.6", {"dataset": "faust-10k", "operator.mflo.neighbours": "40"})],
    average_seeds=True, compare=None,
    compare_note="No operator or distance comparison: this file has MFLO and Manifold Ranking only, as Tables 7.4–7.6 do.",
    about=(
        "Stand-in for thesis Tables 7.4 (PRoNTo 4K, MFLO-15), 7.5 (PRoNTo 10K, MFLO-15) and 7.6 (PRoNTo 10K, MFLO-40), "
        "all with Manifold Ranking. PRoNTo is not here; FAUST-5k (`faust-5k/vtx_5k`: 100 registered meshes, 10 human "
        "subjects × 10 poses; classes = subjects) has the same 10 × 10 design but human bodies instead of toys and "
        "clean registered surfaces instead of scans (no holes, no scanner noise). Each mesh is Poisson-disk sampled to "
        "4000 or 10000 points and randomly rotated, both seeded per shape (the 10K clouds are denser than the ~5K-vertex "
        "meshes). Parameters: MFLO with 15 or 40 neighbours, 100 eigenpairs; descriptors as section 4.2.1 with log "
        "normalisation of all but the SI-HKS (ln(x + 1e-12), the same map for every shape) and the curvature shift "
        "(normals oriented with the tangency term and turned outward by the flux rule; IWKS variance 5, m = 0.3: "
        "PRoNTo's are not given); "
        "FV and SV on a GMM of K = 38 trained on 29 models spread over the order (index floor(i · 100 / 29)); Manifold "
        "Ranking with our defaults. The thesis averages over 4 runs (section 7.4.3); we average over experiment.seed "
        "(it seeds the GMM). 96 cells = 3 (clouds, neighbours) × 4 descriptors × 2 encodings × 4 seeds."))


def load_csv(p):
    with open(p, newline="") as f:
        return list(csv.DictReader(f))


def sel(rows, flt, average_seeds=False):
    """Our cells matching `flt`, one per method. With `average_seeds`, the cells of every seed are
    averaged: each score is the mean over seeds (`<score>_sd` their standard deviation), and the
    interval `<score>_lo`..`<score>_hi` is the envelope of the seeds' 95 % intervals."""
    picked = [r for r in rows if all(r.get(k) == v for k, v in flt.items())]
    if not average_seeds:
        return {method(r): r for r in picked}
    groups = {}
    for r in picked:
        groups.setdefault(method(r), []).append(r)
    out = {}
    for m, rs in groups.items():
        a = {"cell": "+".join(r["cell"] for r in rs), "seeds": str(len(rs))}
        for s in SCORES:
            xs = [float(r[s]) for r in rs]
            mu = sum(xs) / len(xs)
            sd = math.sqrt(sum((x - mu) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
            a[s] = f"{mu:.4f}"
            a[s + "_sd"] = f"{sd:.4f}"
            a[s + "_lo"] = f"{min(float(r[s + '_lo']) for r in rs):.4f}"
            a[s + "_hi"] = f"{max(float(r[s + '_hi']) for r in rs):.4f}"
        out[m] = a
    return out


def signif(stem, score, cell_a, cell_b):
    p = os.path.join(OUT, stem, "significance.csv")
    if not os.path.exists(p):
        return None
    for r in load_csv(p):
        if r["score"] == score and {r["method_a"], r["method_b"]} == {cell_a, cell_b}:
            return r
    return None


def outside_note(ctl):
    """Plain reading of the tool's strict verdict when some shuffled scores fall outside their interval."""
    m = re.search(r"for (\d+) of (\d+) shuffled-label scores \((.*?)\); about ([0-9.]+) are expected", ctl)
    if not m:
        return ""
    k, n, which, exp = m.groups()
    return (f"The tool's verdict is strict (every single score): {k} of {n} shuffled scores lie outside their 95 % "
            f"interval ({which.strip()}), where about {exp} would be expected by chance alone at the 95 % level; "
            "the others contain the chance level "
            f"(chance DCG {ctl_chance(ctl)}). "
            + ("We read this as consistent with chance: no sign that class labels leak into the pipeline; "
               if int(k) <= float(exp) else
               "This is MORE than chance alone explains: the control does NOT sit at chance here, and the cause "
               "(class sizes of 10 and the permutation sd, or a real dependence) is not investigated in this report; ")
            + "the tool's own sentence is reproduced unchanged below.")


def ctl_chance(ctl):
    mch = re.search(r"\| — \|[^\n]*\| chance \|([^\n]*)", ctl)
    return mch.group(1).split("|")[4].strip() if mch else "?"


def agreement_tables(md, ours_by_table):
    for num, (ours, trows2) in ours_by_table.items():
        bo, vo = best({m: float(ours[m]["DCG"]) for m in METHODS})
        bt, vt = best({m: float(trows2[m][4]) for m in METHODS})
        bmo, _ = best({m: float(ours[m]["mAP"]) for m in METHODS})
        bmt, _ = best({m: float(trows2[m][5]) for m in METHODS})
        rho = spearman([float(ours[m]["DCG"]) for m in METHODS], [float(trows2[m][4]) for m in METHODS])
        line = (f"- **Table {num}, best method.** By DCG ours: {', '.join(bo)} ({vo:.4f}); thesis: {', '.join(bt)} "
                f"({vt:.4f}) — {'agree' if set(bo) & set(bt) else 'disagree'}. By mAP ours: {', '.join(bmo)}; thesis: "
                f"{', '.join(bmt)} — {'agree' if set(bmo) & set(bmt) else 'disagree'}. Spearman rank correlation of "
                f"the 8 methods' DCG, ours vs thesis: {rho:+.2f}.")
        # CI: is our best within the CI of our runner-up?
        srt = sorted(METHODS, key=lambda m: -float(ours[m]["DCG"]))
        a, b = ours[srt[0]], ours[srt[1]]
        line += (f" Our runner-up by DCG is {srt[1]} ({b['DCG']}, 95 % interval {b['DCG_lo']}–{b['DCG_hi']}); the best's "
                 f"interval is {a['DCG_lo']}–{a['DCG_hi']}, so the two are {'not separated by their intervals' if float(b['DCG_hi']) >= float(a['DCG_lo']) else 'separated by their intervals'}.")
        md.append(line)
        # FV vs SV per descriptor
        fo = ft = 0
        det = []
        for d in ["HKS", "SIHKS", "WKS", "IWKS"]:
            o = float(ours[f"FV-{d}"]["DCG"]) - float(ours[f"SV-{d}"]["DCG"])
            t = float(trows2[f"FV-{d}"][4]) - float(trows2[f"SV-{d}"][4])
            fo += lab(o, 1, -1) == lab(t, 1, -1)
            det.append(f"{d}: ours {lab(o, 'FV', 'SV')} ({o:+.4f}), thesis {lab(t, 'FV', 'SV')} ({t:+.4f})")
        md.append(f"- **Table {num}, FV vs SV** (DCG of FV − SV per descriptor): {'; '.join(det)}. Same winner in {fo} of 4.")
        # wave vs heat
        det = []
        wo = 0
        for e in ["FV", "SV"]:
            o = max(float(ours[f"{e}-WKS"]["DCG"]), float(ours[f"{e}-IWKS"]["DCG"])) - max(float(ours[f"{e}-HKS"]["DCG"]), float(ours[f"{e}-SIHKS"]["DCG"]))
            t = max(float(trows2[f"{e}-WKS"][4]), float(trows2[f"{e}-IWKS"][4])) - max(float(trows2[f"{e}-HKS"][4]), float(trows2[f"{e}-SIHKS"][4]))
            wo += lab(o, 1, -1) == lab(t, 1, -1)
            det.append(f"{e}: ours {lab(o, 'wave', 'heat')} ({o:+.4f}), thesis {lab(t, 'wave', 'heat')} ({t:+.4f})")
        md.append(f"- **Table {num}, wave (WKS, IWKS) vs heat (HKS, SI-HKS)** (best wave DCG − best heat DCG): {'; '.join(det)}. Same in {wo} of 2.")


def finish(stem, cfg, src, rows, md, ours_by_table):
    # ---------------- Control (one section per dataset in summary.md)
    summ = open(os.path.join(src, "summary.md"), encoding="utf-8").read()
    sections = [m.group(1).strip() for m in re.finditer(r"(## Control.*?)(?=\n## |\Z)", summ, re.S)]
    md += ["## Shuffled-label control", ""]
    if not sections:
        md += ["(no control section in summary.md)", ""]
    best = max(float(r["DCG"]) for r in rows)
    worst = min(float(r["DCG"]) for r in rows)
    for ctl in sections:
        ctl = ctl.replace("## Control", "### Control (copied from summary.md)", 1)
        chance_dcg = ctl_chance(ctl)
        verdict = "sits at chance" if "The control sits at chance" in ctl else "does not sit at chance on every score by the tool's strict test (its sentence ends this section)"
        md += [f"Copied verbatim from `summary.md`'s \"Control\" section. Verdict: the control {verdict} — every "
               "shuffled score's 95 % interval (± 1.96 sd over 200 further permutations) contains the exact chance level "
               f"(chance DCG here is {chance_dcg}; the real-label DCGs of this run range from {worst:.4f} to {best:.4f})." if verdict == "sits at chance" else
               f"Copied verbatim from `summary.md`'s \"Control\" section. Verdict: the control {verdict}. "
               + outside_note(ctl), "", ctl, ""]
    open(os.path.join(HERE, f"{stem}.md"), "w", encoding="utf-8").write("\n".join(md))
    # copies
    dst = os.path.join(HERE, stem)
    os.makedirs(dst, exist_ok=True)
    timing = [f for f in ["timings.csv", "timings.md"] if os.path.exists(os.path.join(src, f))]
    for f in ["scores.csv", "manifest.json"] + timing + [os.path.basename(p) for p in glob.glob(os.path.join(src, "compare-*.csv"))]:
        shutil.copy(os.path.join(src, f), os.path.join(dst, f))
    # Per-dataset files: at the top for one dataset, in <dataset>/ folders for several.
    for f in ["control.csv", "per-class.csv"]:
        if os.path.exists(os.path.join(src, f)):
            shutil.copy(os.path.join(src, f), os.path.join(dst, f))
        for sub in sorted(glob.glob(os.path.join(src, "*", f))):
            ds = os.path.basename(os.path.dirname(sub))
            shutil.copy(sub, os.path.join(dst, f"{ds}-{f}"))
    print("wrote", stem)


def write(stem):
    cfg = EXPERIMENTS[stem]
    src = os.path.join(OUT, stem)
    rows = load_csv(os.path.join(src, "scores.csv"))
    md = [f"# {stem}", "", f"Source: `$THESIS_OUT/{stem}/` (summary.md, scores.csv, compare-*.csv, "
          f"control.md); copies of the small files in `{stem}/`. Generated by `curate.py`.", "",
          "## What it regenerates", "", cfg["about"], "",
          "Conventions: all scores are fractions in [0, 1] as in the thesis's Tables 4.x / 5.x / 7.x (the thesis "
          "gives mAP with 3 decimals, the others with 4); differences are ours − thesis. Thesis values are "
          "transcribed from the thesis text (`../shared/thesis/spectral-signatures-thesis.txt`, the "
          "tab-separated rows under each caption, parsed by curate.py and checked against the text by hand). Second check (`curate.py --check`): every "
          "entry of Tables 4.7 and 5.4 equals the relative DCG change recomputed from the transcribed Tables 4.1–4.6 "
          "and 5.1–5.3 to within 0.01 percentage points (rounding of the 4-decimal DCGs).",
          ""]
    if cfg.get("standin"):
        md += ["**Stand-in data.** The thesis's numbers below are for " + cfg["standin"] + "; ours are for a "
               "different dataset (see above), so the differences measure the datasets and the implementation "
               "together, and only the rankings of methods are comparable in kind.", ""]
    agree = []
    ours_by_table = {}
    for num, flt in cfg["tables"]:
        header, trows, caption = thesis_table(num)
        ours = sel(rows, flt, cfg.get("average_seeds", False))
        ours_by_table[num] = (ours, trows)
        md += [f"## Table {num}" + (" (the LBO cells, base of Table 5.4)" if flt.get("operator.kind") == "lbo" else ""), "",
               f"Thesis caption: {caption.replace('**', '')}", "",
               f"Thesis Table {num}, transcribed from the thesis text:", "",
               "| Method | " + " | ".join(header) + " |", "|---" * (len(header) + 1) + "|"]
        for m in METHODS:
            md.append(f"| {m} | " + " | ".join(trows[m]) + " |")
        filt = ", ".join(f"{k} = {v}" for k, v in flt.items())
        nseeds = next(iter(ours.values())).get("seeds") if ours else None
        avg = (f" Each of ours is the mean over {nseeds} seed(s) (experiment.seed; the cells are listed in `cell`), "
               "as the thesis averages over 4 runs; `sd over seeds` below gives the spread." if nseeds else "")
        md += ["", f"Ours ({filt}; scores.csv) beside the thesis: each cell ours / thesis / difference.{avg}", "",
               "| Method | cell | " + " | ".join(SCORES) + " |", "|---" * (len(SCORES) + 2) + "|"]
        for m in METHODS:
            r = ours[m]
            cells = []
            for j, s in enumerate(SCORES):
                o, t = float(r[s]), float(trows[m][j])
                cells.append(f"{r[s]} / {trows[m][j]} / {fmt_d(o - t)}")
            md.append(f"| {m} | {r['cell']} | " + " | ".join(cells) + " |")
        md.append("")
        if nseeds and int(nseeds) > 1:
            md.append("sd over seeds (ours): " + "; ".join(
                f"{m} " + ", ".join(f"{s} {ours[m][s + '_sd']}" for s in ("DCG", "mAP")) for m in METHODS) + ".")
            md.append("")
        # mean difference per score
        md.append("Mean difference (ours − thesis) over the 8 methods: " + ", ".join(
            f"{s} {fmt_d(sum(float(ours[m][s]) - float(trows[m][j]) for m in METHODS) / 8)}"
            for j, s in enumerate(SCORES)) + ".")
        md.append("")
    if cfg.get("operators_710"):
        agree710 = table_7_10(md, rows, cfg["operators_710"], cfg.get("standin"))
    if cfg["compare"] is None:
        md += ["## Agreement", ""]
        agreement_tables(md, ours_by_table)
        if cfg.get("operators_710"):
            md += agree710
        md.append(cfg.get("compare_note", "No KLBO-over-LBO or EMR-over-Euclidean comparison: this file has KLBO "
                                          "and EMR only, as Tables 5.8 / 5.9 do."))
        md.append("")
        return finish(stem, cfg, src, rows, md, ours_by_table)
    # comparison table
    cnum, col, fname, axis, base, other, what = cfg["compare"]
    header, trows, caption = thesis_table(cnum)
    ci = header.index(col)
    comp = load_csv(os.path.join(src, fname))
    compd = {method(r): r for r in comp}
    md += [f"## Table {cnum} ({col} column: {what})", "",
           f"Thesis caption: {caption.replace('**', '')}", "",
           f"Thesis Table {cnum}, transcribed from the thesis text (all three columns; percent):", "",
           "| Method | " + " | ".join(header) + " |", "|---" * (len(header) + 1) + "|"]
    for m in METHODS:
        md.append(f"| {m} | " + " | ".join(trows[m]) + " |")
    md += ["", f"Ours (`{fname}`: `relative change %` = 100 · (DCG {other} − DCG {base}) / DCG {base}; the thesis's "
           f"entries are the same relative change, e.g. its FV-HKS SHREC'10 "
           + ("0.42 % = (0.9570 − 0.9530) / 0.9530 from Tables 4.1/4.2" if cnum == "4.7" else "2.14 % ≈ (0.9774 − 0.9570) / 0.9570 from Tables 4.2/5.1")
           + f") against the thesis's {col} column, in percent; difference in percentage points. "
           f"`paired test` is significance.csv's paired sign-flip permutation test of the two cells' per-query DCG "
           f"(10,000 flips; p Holm-adjusted over all 120 cell pairs of the score, alpha = 0.05; docs/score.md); `CIs` says whether the two cells' 95 % bootstrap intervals (summary.md `DCG_lo`, `DCG_hi`) overlap.", "",
           f"| Method | DCG {base} (ours) | DCG {other} (ours) | ours % | thesis % | difference (pp) | same sign | paired test (p_holm) | CIs |",
           "|---|---|---|---|---|---|---|---|---|"]
    same = 0
    sig_list = []
    key_rows = {}
    for r in rows:
        key_rows.setdefault(method(r), {})[r[axis]] = r
    for m in METHODS:
        c = compd[m]
        o = float(c["relative change %"])
        t = pct(trows[m][ci])
        s = (o > 0) == (t > 0)
        same += s
        ra, rb = key_rows[m][base], key_rows[m][other]
        sg = signif(stem, "DCG", f"cell-{ra['cell']}", f"cell-{rb['cell']}")
        sgs = f"{'significant' if sg['significant'] == 'true' else 'not significant'} ({float(sg['p_holm']):.3g})" if sg else "—"
        sig_list.append((m, o, sg is not None and sg["significant"] == "true"))
        overlap = not (float(ra["DCG_hi"]) < float(rb["DCG_lo"]) or float(rb["DCG_hi"]) < float(ra["DCG_lo"]))
        md.append(f"| {m} | {c[f'DCG ({base})']} | {c['DCG']} | {o:+.2f} | {t:+.2f} | {o - t:+.2f} | {'yes' if s else 'no'} | {sgs} | {'overlap' if overlap else 'disjoint'} |")
    md.append("")
    md += ["## Agreement", ""]
    agreement_tables(md, ours_by_table)
    pos_o = sum(1 for m in METHODS if float(compd[m]["relative change %"]) > 0)
    pos_t = sum(1 for m in METHODS if pct(trows[m][ci]) > 0)
    nsig = sum(1 for _, o, s in sig_list if s and o > 0)
    nsig_neg = sum(1 for _, o, s in sig_list if s and o < 0)
    md.append(f"- **Table {cnum} ({what}).** {other} beats {base} by DCG in {pos_o} of 8 methods in ours and in {pos_t} "
              f"of 8 in the thesis's {col} column; the sign agrees in {same} of 8. Of ours, {nsig} gains and {nsig_neg} "
              f"losses are significant in the paired test (Holm); the others are within the test's noise "
              f"(see the table above). Disagreeing signs: "
              + (", ".join(f"{m} (ours {float(compd[m]['relative change %']):+.2f} %, thesis {pct(trows[m][ci]):+.2f} %)"
                           for m in METHODS if (float(compd[m]['relative change %']) > 0) != (pct(trows[m][ci]) > 0)) or "none") + ".")
    md.append("")
    md.append("")
    return finish(stem, cfg, src, rows, md, ours_by_table)


def check():
    """Second transcription check: every entry of Tables 4.7 and 5.4 must equal the relative DCG
    change computed from the separately transcribed Tables 4.1-4.6 and 5.1-5.3 (up to rounding)."""
    worst = 0.0
    for cmp, pairs in [("4.7", [("SHREC'10", "4.1", "4.2"), ("SHREC'11", "4.3", "4.4"), ("SHREC'15", "4.5", "4.6")]),
                       ("5.4", [("SHREC'10", "4.2", "5.1"), ("SHREC'11", "4.4", "5.2"), ("SHREC'15", "4.6", "5.3")])]:
        h, r, _ = thesis_table(cmp)
        for col, a, b in pairs:
            _, ra, _ = thesis_table(a)
            _, rb, _ = thesis_table(b)
            for m in METHODS:
                rel = 100 * (float(rb[m][4]) - float(ra[m][4])) / float(ra[m][4])
                d = abs(rel - pct(r[m][h.index(col)]))
                worst = max(worst, d)
                if d > 0.015:
                    print("MISMATCH", cmp, col, m, rel, r[m][h.index(col)])
    print(f"check: largest |recomputed - transcribed| over Tables 4.7 and 5.4: {worst:.4f} pp")


if __name__ == "__main__":
    if sys.argv[1:] == ["--check"]:
        check()
    for s in sys.argv[1:]:
        if s != "--check":
            write(s)
