"""The thesis text and its tables, shared by the curation scripts.

$THESIS is the thesis text (default: ../shared/thesis/spectral-signatures-thesis.txt
beside the repository root). A table is the tab-separated block under its caption
line "Table N: ...": a header row whose first cell is `first`, then rows up to the
first blank line.
"""
import os

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
THESIS = os.environ.get("THESIS", os.path.join(ROOT, "..", "shared", "thesis", "spectral-signatures-thesis.txt"))
LINES = open(THESIS, encoding="utf-8").read().split("\n")


def table(num, first="Method"):
    """(caption line, header cells, rows as lists of cells) of thesis Table `num`."""
    start = next(i for i, l in enumerate(LINES) if l.startswith(f"Table {num}:"))
    i = next(j for j in range(start, start + 40) if LINES[j].startswith(first + "\t"))
    rows = []
    for l in LINES[i + 1:]:
        if not l.strip():
            break
        rows.append(l.split("\t"))
    return LINES[start], LINES[i].split("\t"), rows
