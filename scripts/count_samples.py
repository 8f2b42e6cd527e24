"""Count the shipped demonstrations the way docs/results.md's sample table does: only the
behaviors the four formations run, each row as a switch, the continuation of a state just
entered, the tick before a switch, or a correction (a sample of a testing round).

    python scripts/count_samples.py [DEMOS_FOLDER]      # prints the markdown table

A row is a correction when its episode is past the first round: scripts/make_demos.sh gives
the first round FIRST_ROUND episodes (training plus coverage), and the demonstrator numbers
the episodes of round r from r times that width (hitabc/learning/demonstrate.py).
"""

from __future__ import annotations

import csv
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEMOS = ROOT / "specs" / "formations" / "demos"

#: the behaviors the paper counts samples for, with its counts (LineAssoc is not run by any
#: formation here: our SpreadBetween needs no association, so it is left out on both sides)
PAPER = {"SpreadBetween": 15, "column": 36, "row": 33, "echelon_left": 33, "echelon_right": 33}
#: each formation's controller behaviors; FormLine and FinishLine, shared by all four, are
#: counted once, with the column
CONTROLLERS = {
    "column": ["AlignTailCol", "FormCol", "FormLine", "FinishLine"],
    "row": ["AlignTailRow", "FormRow"],
    "echelon_left": ["AlignTailEchL", "FormEchL"],
    "echelon_right": ["AlignTailEchR", "FormEchR"],
}
#: demonstrated but run by no formation (trainer-only entries)
UNUSED = {"LineAssoc"}
#: scripts/make_demos.sh: the first round's episodes: 10 training and 20 coverage episodes
#: for the Tail's alignment and AlignFront ("circle"); none and 20 coverage episodes for the other "few"; 2
#: training and 20 coverage episodes for the others
CIRCLE = {bs[0] for bs in CONTROLLERS.values()} | {"AlignFront"}
FEW = {"SpreadBetween", "LineAssoc"} | {b for bs in CONTROLLERS.values() for b in bs[1:]}
KINDS = ("switch", "continuation", "tick before", "correction")


def first_round(behavior: str) -> int:
    if behavior in CIRCLE:
        return 30
    return 20 if behavior in FEW else 22


def classify(rows: list[dict[str, str]]) -> Counter[str]:
    """Per kind of KINDS, the rows of one demonstration file."""
    out: Counter[str] = Counter()
    for i, r in enumerate(rows):
        if int(r["episode"]) >= first_round(r["behavior"]):
            out["correction"] += 1
        elif r["kind"] == "switch":
            out["switch"] += 1
        else:
            nxt = rows[i + 1] if i + 1 < len(rows) else None
            before = (
                nxt is not None
                and nxt["kind"] == "switch"
                and (nxt["episode"], nxt["agent"], nxt["state"])
                == (r["episode"], r["agent"], r["state"])
                and int(nxt["step"]) == int(r["step"]) + 1
            )
            out["tick before" if before else "continuation"] += 1
    return out


def count(folder: Path = DEMOS) -> dict[str, Counter[str]]:
    """Per behavior run by the formations, its rows by kind."""
    out: dict[str, Counter[str]] = {}
    for path in sorted(folder.glob("*.csv")):
        with path.open(encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
        if rows and rows[0]["behavior"] not in UNUSED:
            out[rows[0]["behavior"]] = classify(rows)
    return out


def _cells(c: Counter[str]) -> str:
    return " | ".join(str(c[k]) for k in KINDS)


def table(counts: dict[str, Counter[str]]) -> str:
    lines = [
        "| behavior | paper | hitabc | switch | continuation | tick before | correction |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    counted: Counter[str] = Counter()
    paper_total = 0
    rows = [("SpreadBetween", ["SpreadBetween"])] + [
        (f"{f} controller ({', '.join(bs)})", bs) for f, bs in CONTROLLERS.items()
    ]
    for (label, behaviors), key in zip(rows, PAPER, strict=True):
        c: Counter[str] = sum((counts[b] for b in behaviors), Counter())
        counted += c
        paper_total += PAPER[key]
        lines.append(f"| {label} | {PAPER[key]} | {c.total()} | {_cells(c)} |")
    lines.append(
        f"| **the behaviors the paper counts** | **{paper_total}** | **{counted.total()}** "
        f"| {_cells(counted)} |"
    )
    shown = {b for _, bs in rows for b in bs}
    rest: Counter[str] = Counter()
    for b in sorted(set(counts) - shown):
        rest += counts[b]
        lines.append(f"| {b} | - | {counts[b].total()} | {_cells(counts[b])} |")
    everything = counted + rest
    lines.append(
        f"| **all behaviors the formations run** | - | **{everything.total()}** | "
        f"{_cells(everything)} |"
    )
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    print(table(count(Path(argv[0]) if argv else DEMOS)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
