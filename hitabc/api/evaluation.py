"""Evaluating scenarios as `hitabc eval` does: the plan (scenarios x agent counts x seeds),
the sweep that writes runs.csv as runs finish (and resumes from it), and the summary table
and plots written beside it."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hitabc.api.library import Library
from hitabc.core.errors import UsageError

if TYPE_CHECKING:
    from hitabc.formations.evaluate import EvalPlan


def scenario_names(library: Library, names: Sequence[str], where: str) -> list[str]:
    """The scenarios to evaluate: those named, else every scenario of the library (a
    UsageError when it has none; `where` names the library)."""
    out = list(names) or sorted(library.data.scenario_table())
    if not out:
        raise UsageError(
            f"'{where}' has no scenario to evaluate: declare one in the spec "
            "(docs/language.md, Scenarios)"
        )
    return out


def eval_plan(
    scenarios: list[str],
    cells: list[dict[str, int]],
    seeds: int,
    first_seed: int,
    steps: int | None,
    jobs: int,
    scheduler: str | None,
    hold: int | None,
    area: float | None,
) -> EvalPlan:
    """The runs of an evaluation (hitabc.formations.evaluate.EvalPlan); no cell: the
    scenarios' own counts."""
    from hitabc.formations.evaluate import EvalPlan

    return EvalPlan(
        scenarios, cells or [{}], seeds, first_seed, steps, jobs, scheduler, hold=hold, area=area
    )


def output_folder(path: str) -> Path:
    """The folder of an evaluation's files, made if need be (UsageError when it cannot)."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create the output folder '{out}': {e.strerror}") from e
    return out


class Sweep:
    """Every run of a plan (RunError for a scenario the library lacks), written to
    runs.csv as it finishes (`open`); with `resume`, the finished runs of an earlier
    runs.csv are kept and not run again."""

    def __init__(self, library: Library, plan: EvalPlan) -> None:
        self.library, self.plan = library, plan
        #: the runs of the plan
        self.total = len(plan.job_list(library.data))
        self.sink: RunsFile | None = None

    def open(self, out: Path, resume: bool) -> None:
        """Start `out`/runs.csv (UsageError when it cannot be written or resumed from)."""
        self.sink = RunsFile(out / "runs.csv", resume)

    @property
    def remaining(self) -> int:
        """The runs still to run: those runs.csv does not hold already."""
        return self.total - (len(self.sink.keys) if self.sink is not None else 0)

    def run(
        self, progress: Callable[[int], None] | None = None
    ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
        """(every row of the plan in order, the rows run now); runs.csv is rewritten in
        order at the end. `progress(n)`: n more runs finished."""
        from hitabc.formations.evaluate import evaluate, job_key, sort_rows

        lib, plan, sink = self.library.data, self.plan, self.sink
        if sink is None:
            raise UsageError("open the sweep's runs.csv first (Sweep.open)")
        try:
            if progress is None:
                new = evaluate(lib, plan, on_row=sink.add, skip=sink.keys)
            else:
                new = evaluate(lib, plan, progress, on_row=sink.add, skip=sink.keys)
        finally:
            sink.close()
        wanted = {job_key(j) for j in plan.job_list(lib)}
        rows = sort_rows([r for r in sink.kept if sink.key(r) in wanted] + new, plan, lib)
        sink.rewrite(rows)
        return rows, new


def write_summary(rows: list[dict[str, Any]], out: Path) -> tuple[list[dict[str, Any]], str]:
    """summary.md and a plot per scenario in `out`; (the summary rows, the markdown table)."""
    from hitabc.core.fileio import write_text
    from hitabc.formations.evaluate import markdown_table, plot_summary, summarise

    summary = summarise(rows)
    table = markdown_table(summary)
    write_text(out / "summary.md", table)
    plot_summary(summary, str(out))
    return summary, table


class RunsFile:
    """runs.csv, written row by row as runs finish (so that a resumed sweep can continue an
    interrupted one), and rewritten in order at the end."""

    def __init__(self, path: Path, resume: bool) -> None:
        from hitabc.formations.evaluate import RUN_COLUMNS, row_key

        self.path = path
        self.key = row_key
        self.kept: list[dict[str, str]] = []
        if resume and path.exists():
            self.kept = _finished_rows(path)
        self.keys = {row_key(r) for r in self.kept}
        try:
            self._fh = path.open("w", newline="", encoding="utf-8")
        except OSError as e:
            raise UsageError(f"cannot write '{path}': {e.strerror}") from e
        self._w = csv.DictWriter(self._fh, RUN_COLUMNS, extrasaction="ignore", lineterminator="\n")
        self._w.writeheader()
        self._w.writerows(self.kept)
        self._fh.flush()

    def add(self, row: dict[str, Any]) -> None:
        self._w.writerow(row)
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()

    def rewrite(self, rows: list[dict[str, Any]]) -> None:
        from hitabc.core.fileio import write_text
        from hitabc.formations.evaluate import RUN_COLUMNS

        buf = io.StringIO()
        w = csv.DictWriter(buf, RUN_COLUMNS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        write_text(self.path, buf.getvalue())


def _finished_rows(path: Path) -> list[dict[str, str]]:
    """The rows of an earlier runs.csv whose runs finished (a row cut short is left out)."""
    from hitabc.formations.evaluate import RUN_COLUMNS, row_key

    kept = []
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            missing = set(RUN_COLUMNS) - set(reader.fieldnames or [])
            if missing:
                raise UsageError(
                    f"cannot resume from '{path}': it lacks the column(s) "
                    + ", ".join(sorted(missing))
                )
            for row in reader:
                try:
                    row_key(row)
                except (KeyError, ValueError):
                    continue  # a row cut short by the interruption
                if row.get("seconds"):
                    kept.append(row)
    except (OSError, UnicodeDecodeError) as e:
        raise UsageError(f"cannot resume from '{path}': {e}") from e
    return kept
