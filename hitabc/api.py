"""The Python API (docs/api.md): check and compile specs, load and save libraries, train them
from demonstrations, score, explain, draw and run them. Every command of the CLI is a call
of one of these; nothing here prints or exits, and every error is a `hitabc.HitabError`
subclass carrying its diagnostics (file, line, column, code)."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hitabc.compiler.pipeline import compile_specs, library_from
from hitabc.core.catalog import Catalog
from hitabc.core.errors import SpecError
from hitabc.learning.explain import explain as explain_behavior
from hitabc.learning.samples import Demonstrations, demo_files, load_demos
from hitabc.learning.score import Score, score_demos
from hitabc.learning.train import checked_options, train_from_demos
from hitabc.library import check_library, dumps, save_library
from hitabc.model.check import CheckResult
from hitabc.model.check import check as check_specs
from hitabc.render import render_behavior, render_hierarchy, render_tree
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.simulate import RunResult, simulate

#: A path, or several: what every function taking files accepts.
Paths = str | os.PathLike[str] | Iterable[str | os.PathLike[str]]


def _paths(paths: Paths) -> list[str]:
    if isinstance(paths, str | os.PathLike):
        return [os.fspath(paths)]
    return [os.fspath(p) for p in paths]


def primitive_catalog(primitives: Sequence[str] = ()) -> Catalog:
    """The built-in primitives plus those the named Python modules register (their code runs:
    name only modules you trust)."""
    catalog = Catalog.builtin()
    if primitives:
        from hitabc.runtime.primitives import load_user_module  # only when a module is named

    for name in primitives:
        for spec in load_user_module(name):
            catalog.add(spec)
    return catalog


def check(paths: Paths, *, primitives: Sequence[str] = ()) -> CheckResult:
    """Parse and validate .hitab files with their includes. Raises SpecError carrying every
    error; the result holds the validated program and any warnings."""
    result = check_specs(_paths(paths), primitive_catalog(primitives))
    if not result.ok:
        error = SpecError(result.errors)
        error.sources = result.sources  # type: ignore[attr-defined]
        raise error
    return result


def compile(  # noqa: A001 - the name users look for, as re.compile
    paths: Paths, *, entries: Sequence[str] | None = None, primitives: Sequence[str] = ()
) -> Library:
    """Check and compile .hitab files into a library (raises SpecError). `entries`: the
    behaviors to compile as entry points (default: every behavior that takes no arguments)."""
    catalog = primitive_catalog(primitives)
    data, result = compile_specs(_paths(paths), catalog, entries)
    return Library(data, catalog=catalog, warnings=tuple(result.diagnostics))


def load(path: str | os.PathLike[str], *, primitives: Sequence[str] = ()) -> Library:
    """A library file (compiled or trained JSON), checked before use (raises LibraryError);
    a .hitab path is compiled instead."""
    catalog = primitive_catalog(primitives)
    return Library(library_from(os.fspath(path), catalog), catalog=catalog)


@dataclass(frozen=True)
class DemonstrationFiles:
    """Demonstration CSVs found on disk: each path a CSV or a folder of them. Their rows are
    read and checked against a library when it trains or is scored on them."""

    files: tuple[Path, ...]

    def read(self, library: Library) -> Demonstrations:
        """Every sample, checked against `library`'s behaviors (raises DemoError)."""
        return load_demos(self.files, library.data)


def read_demonstrations(paths: Paths) -> DemonstrationFiles:
    """Find the demonstration CSVs of `paths` (raises DemoError for a missing file or an
    empty folder)."""
    return DemonstrationFiles(tuple(demo_files(_paths(paths))))


def _demonstrations(demos: DemonstrationFiles | Paths, library: Library) -> Demonstrations:
    found = demos if isinstance(demos, DemonstrationFiles) else read_demonstrations(demos)
    return found.read(library)


@dataclass(frozen=True)
class Run:
    """The outcome of one run: where every agent ended and what it was doing."""

    entry: str
    seed: int
    #: Ticks run, and whether the entry behavior reached Done within them.
    steps: int
    done: bool
    seconds: float
    #: (n, 2) positions and (n,) headings in degrees, at the start and at the end.
    start_positions: np.ndarray
    start_headings: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    #: (n,) group index of every agent under its controller.
    groups: np.ndarray
    #: (n,) the innermost behavior and state each agent is in at the end.
    behaviors: np.ndarray
    states: np.ndarray
    #: (ticks recorded, n, 2) positions along the way, when `trajectory=True`.
    trajectory: np.ndarray | None = None
    result: RunResult | None = field(default=None, repr=False, compare=False)


class Library:
    """A compiled or trained library: the behaviors of a spec with their transition
    functions, ready to train, explain, draw, save and run."""

    def __init__(
        self,
        data: dict[str, Any],
        *,
        catalog: Catalog | None = None,
        warnings: tuple[Any, ...] = (),
    ) -> None:
        self.data = data
        self.catalog = catalog or Catalog.builtin()
        #: Warnings of the check that compiled it (none for a loaded file).
        self.warnings = warnings

    def __repr__(self) -> str:
        return f"<hitabc.Library {self.kind}: {len(self.behaviors)} behaviors>"

    @property
    def kind(self) -> str:
        """'compiled' or 'trained'."""
        return str(self.data["kind"])

    @property
    def behaviors(self) -> list[str]:
        """Every behavior name, sorted."""
        return sorted(self.data["behaviors"])

    @property
    def entries(self) -> list[str]:
        """The behaviors that can be run, sorted."""
        return sorted(self.data["entries"])

    def train(
        self,
        demos: DemonstrationFiles | Paths,
        *,
        learner: str = "tree",
        max_depth: int | None = None,
        min_samples_leaf: int = 1,
        k: int = 1,
        seed: int = 0,
    ) -> Library:
        """A new, trained library: one classifier per (behavior, state) with samples
        (docs/learning.md). This library is left as it is."""
        options = checked_options(learner, max_depth, min_samples_leaf, k)
        trained = train_from_demos(self.data, _demonstrations(demos, self), learner, options, seed)
        return Library(trained, catalog=self.catalog)

    def score(self, demos: DemonstrationFiles | Paths) -> Score:
        """How many held-out samples the transitions reproduce, per behavior and state."""
        return score_demos(self.data, _demonstrations(demos, self))

    def explain(self, behavior: str | None = None) -> str:
        """Each state's transition as if/else rules, for one behavior or all of them."""
        names = [behavior] if behavior is not None else self.behaviors
        return "\n".join(explain_behavior(self.data, name) for name in names)

    def render(self, behavior: str | None = None, *, hierarchy: bool = False) -> str:
        """Graphviz DOT of one HFA, or of the hierarchy (under `behavior`, or all of it)."""
        if hierarchy:
            return render_hierarchy(self.data, behavior)
        if behavior is None:
            raise ValueError("name the behavior to draw, or pass hierarchy=True")
        return render_behavior(self.data, behavior)

    def tree(self, behavior: str | None = None) -> str:
        """The behavior hierarchy as an indented text tree."""
        return render_tree(self.data, behavior)

    def run(
        self,
        entry: str,
        *,
        agents: Mapping[str, int] | int | None = None,
        seed: int = 0,
        steps: int = 2000,
        until_done: bool = True,
        teams: int = 1,
        trajectory: bool = False,
    ) -> Run:
        """Run an entry behavior in a fresh world placed from `seed`. `agents`: agents per
        group name (unnamed groups get 1), or a count for a behavior of basic agents."""
        program = RuntimeProgram(self.data)
        program.entry(entry)
        counts = {"*": agents} if isinstance(agents, int) else dict(agents or {})
        result = simulate(
            program,
            entry,
            counts,
            steps,
            seed=seed,
            teams=teams,
            until_done=until_done,
            keep_trajectory=trajectory,
        )
        world = result.engine.world
        behaviors, states = result.engine.leaf_names()
        return Run(
            entry=entry,
            seed=seed,
            steps=result.steps,
            done=result.done,
            seconds=result.seconds,
            start_positions=result.start_pos,
            start_headings=result.start_heading,
            positions=world.pos.copy(),
            headings=world.heading.copy(),
            groups=world.group.copy(),
            behaviors=np.asarray(behaviors, dtype=str),
            states=np.asarray(states, dtype=str),
            trajectory=result.trajectory,
            result=result,
        )

    def to_json(self) -> str:
        """The library file's text (docs/library-format.md)."""
        return dumps(self.data)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the library file atomically: a failure never leaves half a file."""
        check_library(self.data, os.fspath(path), None)
        save_library(self.data, os.fspath(path))
