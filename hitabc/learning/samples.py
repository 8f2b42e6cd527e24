"""Demonstration CSVs (docs/demonstrations.md): reading them, checking every row against the
library they train, and writing them. Any problem in any file is reported with its file, row
and column, all at once; a bad row is never silently dropped."""

from __future__ import annotations

import csv
import enum
import io
import math
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hitabc.core.errors import DemoError, Diagnostic, Span
from hitabc.core.fileio import atomic_open
from hitabc.core.names import did_you_mean
from hitabc.core.vocabulary import DONE

#: The columns every demonstration file has, in their conventional order; the behavior's
#: features follow, headed as written in the spec.
FIXED_COLUMNS = ("behavior", "episode", "step", "agent", "state", "next_state", "kind")
MAX_DEMO_BYTES = 512 * 1024 * 1024

_INTEGER = re.compile(r"[0-9]+")
_DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_NOT_FINITE = re.compile(r"[+-]?(nan|inf|infinity)", re.IGNORECASE)


class SampleKind(enum.Enum):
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
        elif p.exists():
            found.append(p)
        else:
            diags.append(Diagnostic("E006", "no such file or directory", Span(str(p), 0, 0)))
    if not given:
        diags.append(
            Diagnostic("E060", "no demonstration files given", Span("<command line>", 0, 0))
        )
    return found, diags


def load_demos(paths: Iterable[str | Path], library: Mapping[str, Any]) -> Demonstrations:
    """Read and check every demonstration file; raise DemoError listing every problem."""
    files, diags = _find_files(paths)
    demos = Demonstrations()
    for path in files:
        samples, found = read_demo_file(path, library)
        diags.extend(found)
        demos.files.append(str(path))
        for s in samples:
            demos.samples.setdefault(s.behavior, []).append(s)
    if any(d.is_error for d in diags):
        raise DemoError(diags)
    return demos


def read_demo_file(
    path: str | Path, library: Mapping[str, Any]
) -> tuple[list[Sample], list[Diagnostic]]:
    """The samples of one file and every problem found in it."""
    text, diags = _read_text(Path(path))
    if text is None:
        return [], diags
    checker = _FileChecker(str(path), library)
    return checker.run(text), checker.diags


def _read_text(path: Path) -> tuple[str | None, list[Diagnostic]]:
    where = Span(str(path), 0, 0)
    try:
        if path.stat().st_size > MAX_DEMO_BYTES:
            return None, [Diagnostic("E004", f"file is larger than {MAX_DEMO_BYTES} bytes", where)]
        data = path.read_bytes()
    except OSError as e:
        return None, [Diagnostic("E006", f"cannot read: {e.strerror}", where)]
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


def _records(text: str) -> Iterator[tuple[int, list[str] | None, str]]:
    """(first line of the record, its cells or None when malformed, the CSV error)."""
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    line = 1
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            yield line, None, str(e)
            line = reader.line_num + 1
            continue
        yield line, cells, ""
        line = reader.line_num + 1


def _shown(text: str, limit: int = 40) -> str:
    """A cell as it may appear in a message: quoted, control characters escaped, short."""
    safe = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return f"'{safe[:limit]}...'" if len(safe) > limit else f"'{safe}'"


def _csv_problem(err: str) -> str:
    if "end of data" in err:
        return "a quoted cell starting in this row is never closed"
    return f"malformed CSV: {err}"


# -- checking one file ---------------------------------------------------------------------
@dataclass
class _Repeat:
    """A bad name repeated over many rows is reported once, at its first row, with a count."""

    code: str
    message: str
    span: Span
    hint: str = ""
    rows: int = 0


class _FileChecker:
    """Checks one demonstration file: the header, then each row; collects every diagnostic."""

    def __init__(self, path: str, library: Mapping[str, Any]) -> None:
        self.path = path
        self.library = library
        self.behaviors: Mapping[str, Any] = library.get("behaviors", {})
        self.diags: list[Diagnostic] = []
        self.columns: dict[str, int] = {}  # header name -> 0-based cell index
        self.header: list[str] = []
        self.header_line = 0
        self.behavior: str | None = None  # the file's behavior, when it is known
        self.repeats: dict[tuple[str, int, str], _Repeat] = {}
        self.row_failed = False

    def error(self, code: str, message: str, line: int, col: int, hint: str = "") -> None:
        self.row_failed = True
        self.diags.append(Diagnostic(code, message, Span(self.path, line, col), hint=hint))

    def repeat(
        self, code: str, message: str, line: int, col: int, value: str, hint: str = ""
    ) -> None:
        self.row_failed = True
        key = (code, col, value)
        if key not in self.repeats:
            self.repeats[key] = _Repeat(code, message, Span(self.path, line, col), hint)
        self.repeats[key].rows += 1

    # -- the whole file ---------------------------------------------------------------------
    def run(self, text: str) -> list[Sample]:
        records = [
            (n, cells, err)
            for n, cells, err in _records(text)
            if cells is None or any(c.strip() for c in cells)
        ]
        if not records:
            self.error(
                "E060",
                "empty demonstration file",
                1,
                1,
                hint="the first line names the columns: " + ",".join(FIXED_COLUMNS),
            )
            return []
        (self.header_line, head, err), rows = records[0], records[1:]
        if head is None:
            self.error("E069", f"{_csv_problem(err)} (in the header)", self.header_line, 0)
            return []
        if not self._check_header([c.strip() for c in head]):
            return []
        if not rows:
            self.error("E060", "the file has a header but no samples", self.header_line, 1)
            return []
        good = list(self._check_shapes(rows))
        self._choose_behavior(good)
        self._check_feature_columns()
        samples = [s for n, cells in good if (s := self._check_row(n, cells)) is not None]
        self._flush_repeats()
        return samples if not any(d.is_error for d in self.diags) else []

    def _flush_repeats(self) -> None:
        for r in self.repeats.values():
            more = f"; {r.rows} rows, the first here" if r.rows > 1 else ""
            self.diags.append(Diagnostic(r.code, r.message + more, r.span, hint=r.hint))

    # -- header -----------------------------------------------------------------------------
    def _check_header(self, names: list[str]) -> bool:
        """Map column names to positions; False when the first line is no header at all."""
        line = self.header_line
        self.header = names
        if not set(names) & set(FIXED_COLUMNS):
            self.error(
                "E061",
                "missing header: the first line must name the columns",
                line,
                1,
                hint="start the file with: "
                + ",".join(FIXED_COLUMNS)
                + ",<each feature as written in the spec>",
            )
            return False
        for i, name in enumerate(names, start=1):
            if not name:
                self.error("E061", f"column {i} has no name", line, i)
            elif name in self.columns:
                self.error(
                    "E061",
                    f"duplicate column '{name}' (first at column {self.columns[name] + 1})",
                    line,
                    i,
                )
            else:
                self.columns[name] = i - 1
        for name in FIXED_COLUMNS:
            if name not in self.columns:
                self.error(
                    "E061",
                    f"missing column '{name}'{did_you_mean(name, names)}",
                    line,
                    0,
                    hint="the fixed columns are " + ",".join(FIXED_COLUMNS),
                )
        return True

    def _check_shapes(
        self, rows: Sequence[tuple[int, list[str] | None, str]]
    ) -> Iterator[tuple[int, list[str]]]:
        width = len(self.header)
        for line, cells, err in rows:
            if cells is None:
                self.error(
                    "E069",
                    _csv_problem(err),
                    line,
                    0,
                    hint="quote a cell that holds a comma or a quote, and double a "
                    'quote inside a quoted cell (""), as in RFC 4180',
                )
            elif len(cells) != width:
                col = min(len(cells), width) + 1
                self.error(
                    "E069", f"row has {len(cells)} cells but the header has {width}", line, col
                )
            else:
                yield line, [c.strip() for c in cells]

    # -- which behavior the file trains ------------------------------------------------------
    def _choose_behavior(self, rows: Sequence[tuple[int, list[str]]]) -> None:
        """One behavior per file: the most common value of the behavior column; a row naming
        another is an error (E063), and an unknown name is reported once (E062)."""
        col = self.columns.get("behavior")
        if col is None or not rows:
            return
        values = [cells[col] for _, cells in rows]
        tally: dict[str, int] = {}
        for v in values:
            tally[v] = tally.get(v, 0) + 1
        main = max(tally, key=lambda v: tally[v])  # the first among equals
        for line, cells in rows:
            name = cells[col]
            if name not in self.behaviors:
                self.repeat(
                    "E062",
                    self._unknown_behavior(name),
                    line,
                    col + 1,
                    name,
                    hint=self._alias_hint(name),
                )
            elif name != main:
                self.repeat(
                    "E063",
                    f"this file holds samples of '{main}', but this row is for '{name}'",
                    line,
                    col + 1,
                    name,
                    hint=f"put the samples of '{name}' in a file of their own, e.g. {name}.csv",
                )
        self.behavior = main if main in self.behaviors else None

    def _unknown_behavior(self, name: str) -> str:
        if not name:
            return "the behavior cell is empty"
        if name in self.library.get("aliases", {}):
            return f"'{name}' is an alias; demonstrations train the behavior it renames"
        return f"unknown behavior {_shown(name)}{did_you_mean(name, self.behaviors)}"

    def _alias_hint(self, name: str) -> str:
        aliases = self.library.get("aliases", {})
        seen = set()
        while name in aliases and name not in seen:
            seen.add(name)
            name = aliases[name].get("base", "")
        if seen and name in self.behaviors:
            return (
                f"aliases share the transitions of '{name}': record the behavior as "
                f"'{name}', with its features as written in its declaration"
            )
        return ""

    def _check_feature_columns(self) -> None:
        if self.behavior is None:
            return
        declared = self.behaviors[self.behavior]["features"]
        present = [n for n in self.columns if n not in FIXED_COLUMNS]
        extra = [n for n in present if n not in declared]
        for name in declared:
            if name not in self.columns:
                self.error(
                    "E065",
                    f"missing feature column '{name}' of behavior "
                    f"'{self.behavior}'{did_you_mean(name, extra)}",
                    self.header_line,
                    0,
                    hint="head the column exactly as the feature is written in the "
                    "spec; quote it when it holds a comma",
                )
        for name in extra:
            self.error(
                "E065",
                f"column '{name}' is not a feature of '{self.behavior}' "
                f"(its features: {', '.join(declared) or 'none'})",
                self.header_line,
                self.columns[name] + 1,
            )

    # -- rows -------------------------------------------------------------------------------
    def _check_row(self, line: int, cells: list[str]) -> Sample | None:
        self.row_failed = False
        episode = self._integer(line, cells, "episode")
        step = self._integer(line, cells, "step")
        agent = self._agent(line, cells)
        kind = self._kind(line, cells)
        state, next_state = self._states(line, cells, kind)
        values = self._values(line, cells)
        if (
            self.row_failed
            or self.behavior is None
            or episode is None
            or step is None
            or kind is None
            or state is None
            or next_state is None
            or values is None
        ):
            return None
        return Sample(
            self.behavior, episode, step, agent, state, next_state, kind, values, self.path, line
        )

    def _cell(self, cells: list[str], name: str) -> tuple[str, int] | None:
        col = self.columns.get(name)
        return None if col is None else (cells[col], col + 1)

    def _integer(self, line: int, cells: list[str], name: str) -> int | None:
        found = self._cell(cells, name)
        if found is None:
            return None
        text, col = found
        if not _INTEGER.fullmatch(text):
            what = "empty" if not text else _shown(text)
            self.error("E068", f"{name} must be a non-negative integer, not {what}", line, col)
            return None
        return int(text)

    def _agent(self, line: int, cells: list[str]) -> str:
        found = self._cell(cells, "agent")
        if found is not None and not found[0]:
            self.error(
                "E068",
                "the agent cell is empty",
                line,
                found[1],
                hint="name the demonstrating agent, e.g. its index",
            )
        return found[0] if found else ""

    def _kind(self, line: int, cells: list[str]) -> SampleKind | None:
        found = self._cell(cells, "kind")
        if found is None:
            return None
        text, col = found
        try:
            return SampleKind(text)
        except ValueError:
            self.repeat(
                "E067",
                f"sample kind must be 'switch' or 'continuation', not "
                f"{_shown(text)}{did_you_mean(text, [k.value for k in SampleKind])}",
                line,
                col,
                text,
            )
            return None

    def _states(
        self, line: int, cells: list[str], kind: SampleKind | None
    ) -> tuple[str | None, str | None]:
        col = self.columns.get("behavior")
        if self.behavior is None or col is None or cells[col] != self.behavior:
            return None, None
        states = self.behaviors[self.behavior]["states"]
        state = self._state(line, cells, "state", states)
        next_state = self._state(line, cells, "next_state", states)
        if kind is SampleKind.CONTINUATION and state and next_state and state != next_state:
            col = self.columns["next_state"] + 1
            self.error(
                "E067",
                f"a continuation sample stays in its state, but this one goes "
                f"from '{state}' to '{next_state}'",
                line,
                col,
                hint="a switch changes state; the continuation after it repeats the "
                "new state as both state and next_state",
            )
            return None, None
        return state, next_state

    def _state(self, line: int, cells: list[str], name: str, states: list[str]) -> str | None:
        found = self._cell(cells, name)
        if found is None:
            return None
        text, col = found
        if text in states and not (name == "state" and text == DONE):
            return text
        if text == DONE:
            message = (
                "'Done' is never a current state: Done returns to Start at once, so "
                "record the sample with state 'Start'"
            )
        elif not text:
            message = f"the {name} cell is empty"
        else:
            message = (
                f"unknown {name.replace('_', ' ')} {_shown(text)} of '{self.behavior}'"
                f"{did_you_mean(text, states)}"
            )
        self.repeat(
            "E064",
            message,
            line,
            col,
            text,
            hint=f"the states of '{self.behavior}' are {', '.join(states)}",
        )
        return None

    def _values(self, line: int, cells: list[str]) -> tuple[float, ...] | None:
        if self.behavior is None:
            for name, col in self.columns.items():
                if name not in FIXED_COLUMNS:
                    self._number(line, cells[col], col + 1, name, "number")
            return None
        b = self.behaviors[self.behavior]
        out: list[float | None] = []
        for name, ftype in zip(b["features"], b["feature_types"], strict=True):
            column = self.columns.get(name)
            out.append(
                None
                if column is None
                else self._number(line, cells[column], column + 1, name, ftype)
            )
        return None if None in out else tuple(v for v in out if v is not None)

    def _number(self, line: int, text: str, col: int, name: str, ftype: str) -> float | None:
        where = f"{name} (column {col})"
        if _NOT_FINITE.fullmatch(text):
            what = "NaN" if text.lower().lstrip("+-") == "nan" else "infinite"
            self.error(
                "E066",
                f"{where}: {what} ({_shown(text)}) is not a value a learner can use",
                line,
                col,
                hint="record the value the agent sensed; a missing target has a defined value",
            )
            return None
        if not _DECIMAL.fullmatch(text):
            what = "the cell is empty" if not text else f"{_shown(text)} is not a number"
            self.error("E066", f"{where}: {what}", line, col)
            return None
        value = float(text)
        if not math.isfinite(value):
            self.error("E066", f"{where}: {_shown(text)} is too large", line, col)
            return None
        if ftype == "flag" and value not in (0.0, 1.0):
            self.error("E066", f"{where}: a flag feature is 0 or 1, not {_shown(text)}", line, col)
            return None
        return value


# -- writing -------------------------------------------------------------------------------
def demo_header(library: Mapping[str, Any], behavior: str) -> list[str]:
    """The header row of a demonstration file for `behavior`."""
    return [*FIXED_COLUMNS, *library["behaviors"][behavior]["features"]]


def demo_row(sample: Sample) -> list[str]:
    values = [repr(float(v)) for v in sample.values]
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
    path: str | Path, library: Mapping[str, Any], behavior: str, samples: Iterable[Sample]
) -> None:
    """Write one behavior's samples atomically, in the format load_demos reads."""
    with atomic_open(path, "w") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(demo_header(library, behavior))
        writer.writerows(demo_row(s) for s in samples)
