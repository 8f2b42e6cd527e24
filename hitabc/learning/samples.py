"""Demonstration CSVs (docs/demonstrations.md): reading them, checking every row against the
library they train, and writing them. Any problem in any file is reported with its file, row
and column, all at once; a bad row is never silently dropped."""

from __future__ import annotations

import csv
import enum
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from hitabc.core.errors import DemoError, Diagnostic, Span
from hitabc.core.fileio import atomic_open
from hitabc.core.inputs import DEMONSTRATIONS as DEMO_CAP
from hitabc.core.inputs import InputError, read_input
from hitabc.library.model import LibraryData

#: The columns every demonstration file has, in their conventional order; the behavior's
#: features follow, headed as written in the spec.
FIXED_COLUMNS = ("behavior", "episode", "step", "agent", "state", "next_state", "kind")
#: The default cap (HITABC_MAX_DEMO_BYTES raises it: hitabc/core/inputs.py).
MAX_DEMO_BYTES = DEMO_CAP.default
#: decimals of a feature value in a demonstration CSV recorded from presses (the scripted
#: demonstrator's and the studio's)
CSV_DIGITS = 6


class SampleKind(enum.StrEnum):
    """A switch records (state, features, new state) when the trainer changes behavior; a
    continuation records (new state, features, new state) for a behavior meant to continue."""

    SWITCH = "switch"
    CONTINUATION = "continuation"


@dataclass(frozen=True)
class Sample:
    """One demonstrated transition; `values` follow the behavior's feature order."""

    behavior: str
    episode: int
    step: int
    agent: str
    state: str
    next_state: str
    kind: SampleKind
    values: tuple[float, ...]
    file: str = ""
    line: int = 0


@dataclass
class Demonstrations:
    """Every sample of some demonstration files, grouped by behavior in file and row order."""

    files: list[str] = field(default_factory=list)
    samples: dict[str, list[Sample]] = field(default_factory=dict)
    #: Files left out for a behavior the library lacks (load_demos(skip_unknown=True)):
    #: (file, behavior).
    skipped: list[tuple[str, str]] = field(default_factory=list)

    def states(self, behavior: str) -> list[str]:
        """The current states that have samples, in order of first appearance."""
        return list(dict.fromkeys(s.state for s in self.samples.get(behavior, ())))

    def for_state(self, behavior: str, state: str) -> tuple[np.ndarray, list[str]]:
        """The learning problem of one slot: X (n, features) and the next state of each row."""
        rows = [s for s in self.samples.get(behavior, ()) if s.state == state]
        width = len(rows[0].values) if rows else 0
        X = np.array([s.values for s in rows], dtype=np.float64).reshape(len(rows), width)
        return X, [s.next_state for s in rows]

    def counts(self) -> dict[str, dict[str, int]]:
        """Samples per behavior and current state, both sorted by name."""
        out: dict[str, dict[str, int]] = {}
        for behavior in sorted(self.samples):
            per: dict[str, int] = {}
            for s in self.samples[behavior]:
                per[s.state] = per.get(s.state, 0) + 1
            out[behavior] = dict(sorted(per.items()))
        return out


# -- finding the files ---------------------------------------------------------------------
def demo_files(paths: Iterable[str | Path]) -> list[Path]:
    """Each path is a CSV file or a directory of them (`*.csv`, not recursive, by name)."""
    found, diags = _find_files(paths)
    if diags:
        raise DemoError(diags)
    return found


def _find_files(paths: Iterable[str | Path]) -> tuple[list[Path], list[Diagnostic]]:
    found: list[Path] = []
    diags: list[Diagnostic] = []
    given = [Path(p) for p in paths]
    for p in given:
        if p.is_dir():
            inside = sorted(x for x in p.glob("*.csv") if x.is_file())
            if not inside:
                diags.append(
                    Diagnostic(
                        "E060", f"no demonstration files (*.csv) in '{p}'", Span(str(p), 0, 0)
                    )
                )
            found.extend(inside)
        elif p.exists() or os.path.islink(p):  # a symlink loop is reported when read
            found.append(p)
        else:
            diags.append(Diagnostic("E006", "no such file or directory", Span(str(p), 0, 0)))
    if not given:
        diags.append(
            Diagnostic("E060", "no demonstration files given", Span("<command line>", 0, 0))
        )
    return found, diags


def load_demos(
    paths: Iterable[str | Path], library: LibraryData, skip_unknown: bool = False
) -> Demonstrations:
    """Read and check every demonstration file; raise DemoError listing every problem.
    With `skip_unknown`, a file whose only problem is a behavior the library lacks is left
    out (and listed in `skipped`) instead."""
    files, diags = _find_files(paths)
    demos = Demonstrations()
    for path in files:
        samples, found = read_demo_file(path, library)
        unknown = [d for d in found if d.code == "E062"]
        if skip_unknown and unknown and all(d.code == "E062" for d in found if d.is_error):
            demos.skipped.append((str(path), _unknown_name(path, unknown[0])))
            continue
        diags.extend(found)
        demos.files.append(str(path))
        for s in samples:
            demos.samples.setdefault(s.behavior, []).append(s)
    if any(d.is_error for d in diags):
        raise DemoError(diags)
    return demos


def _unknown_name(path: str | Path, diag: Diagnostic) -> str:
    """The behavior an E062 names, as the file's stem when the message does not quote it."""
    match = re.search(r"'([^']*)'", diag.message)
    return match.group(1) if match else Path(path).stem


def read_demo_file(path: str | Path, library: LibraryData) -> tuple[list[Sample], list[Diagnostic]]:
    """The samples of one file and every problem found in it."""
    text, diags = _read_text(Path(path))
    if text is None:
        return [], diags
    from hitabc.learning.demo_check import FileChecker  # it builds this module's Samples

    checker = FileChecker(str(path), library)
    return checker.run(text), checker.diags


def _read_text(path: Path) -> tuple[str | None, list[Diagnostic]]:
    where = Span(str(path), 0, 0)
    try:
        data = read_input(str(path), DEMO_CAP, where)
    except InputError as e:
        return None, e.diagnostics
    try:
        return data.decode("utf-8-sig"), []
    except UnicodeDecodeError as e:
        bom = 3 if data.startswith(b"\xef\xbb\xbf") else 0
        start = e.start + bom  # the decoder counts from after the byte-order mark
        line = data[:start].count(b"\n") + 1
        line_start = max(data.rfind(b"\n", 0, start) + 1, bom)
        col = len(data[line_start:start].decode("utf-8")) + 1  # in characters
        hint = "save the file as UTF-8" + (
            " (it looks like UTF-16)" if data[:2] in (b"\xff\xfe", b"\xfe\xff") else ""
        )
        return None, [
            Diagnostic(
                "E003",
                f"file is not UTF-8: byte 0x{data[start]:02x} cannot be decoded",
                Span(str(path), line, col),
                hint=hint,
            )
        ]


# -- writing -------------------------------------------------------------------------------
def demo_header(library: LibraryData, behavior: str) -> list[str]:
    """The header row of a demonstration file for `behavior`."""
    return [*FIXED_COLUMNS, *library.behaviors[behavior].features]


def demo_row(sample: Sample, digits: int | None = None) -> list[str]:
    """One row of a demonstration file; `digits`: values rounded to so many decimals."""
    values = [repr(float(v) if digits is None else round(float(v), digits)) for v in sample.values]
    return [
        sample.behavior,
        str(sample.episode),
        str(sample.step),
        sample.agent,
        sample.state,
        sample.next_state,
        sample.kind.value,
        *values,
    ]


def write_demo_csv(
    path: str | Path,
    library: LibraryData,
    behavior: str,
    samples: Iterable[Sample],
    digits: int | None = None,
) -> None:
    """Write one behavior's samples atomically, in the format load_demos reads (the one
    writer of demonstration files). `digits`: values rounded to so many decimals."""
    with atomic_open(path, "w") as fh:
        write_demo_rows(fh, library, behavior, samples, digits)


def write_demo_rows(
    fh: IO[str],
    library: LibraryData,
    behavior: str,
    samples: Iterable[Sample],
    digits: int | None = None,
) -> None:
    """Write a demonstration file's header and rows to an open text file (write_demo_csv)."""
    writer = csv.writer(fh, lineterminator="\n")
    writer.writerow(demo_header(library, behavior))
    writer.writerows(demo_row(s, digits) for s in samples)
