"""The root of the Python API (docs/api.md): check and compile specs, load and save
libraries, train them from demonstrations, score, explain, draw and run them. Nothing here
prints or exits; every error is a `hitabc.HitabError` subclass carrying its diagnostics
(file, line, column, code). Each phase is imported by the call that needs it, so that a
command pays only for what it uses (benchmarks/startup.py)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hitabc.core.catalog import Catalog
from hitabc.core.errors import SpecError

if TYPE_CHECKING:
    import numpy as np

    from hitabc.learning.samples import Demonstrations
    from hitabc.learning.score import Score
    from hitabc.library import LibraryData
    from hitabc.model.check import CheckResult
    from hitabc.runtime.simulate import RunResult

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


def validate(paths: Paths, *, primitives: Sequence[str] = ()) -> CheckResult:
    """Parse and validate .hitab files with their includes; the result holds every error and
    warning (`check` raises on errors instead)."""
    from hitabc.model.check import check as check_specs

    return check_specs(_paths(paths), primitive_catalog(primitives))


def check(paths: Paths, *, primitives: Sequence[str] = ()) -> CheckResult:
    """Parse and validate .hitab files with their includes. Raises SpecError carrying every
    error; the result holds the validated program and any warnings."""
    result = validate(paths, primitives=primitives)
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
    from hitabc.compiler.pipeline import compile_specs

    catalog = primitive_catalog(primitives)
    data, result = compile_specs(_paths(paths), catalog, entries)
    warnings = tuple(d for d in result.diagnostics if d not in result.errors)
    return Library(data, catalog=catalog, warnings=warnings)


def load(path: str | os.PathLike[str], *, primitives: Sequence[str] = ()) -> Library:
    """A library file (compiled or trained JSON), checked before use (raises LibraryError);
    a .hitab path is compiled instead."""
    from hitabc.compiler.pipeline import library_from

    catalog = primitive_catalog(primitives)
    return Library(library_from(os.fspath(path), catalog), catalog=catalog)


def load_file(path: str | os.PathLike[str]) -> Library:
    """A library file only (compiled or trained JSON; a spec is refused), checked before
    use (raises LibraryError)."""
    from hitabc.library import read_library

    return Library(read_library(os.fspath(path)))


def image(dot: str, fmt: str) -> bytes:
    """A DOT drawing (`Library.render`) as "svg" or "png" bytes, drawn by Graphviz's `dot`
    program (hitabc.api.GraphvizError when it is missing or fails)."""
    from hitabc.render import to_image

    return to_image(dot, fmt)


@dataclass(frozen=True)
class DemonstrationFiles:
    """Demonstration CSVs found on disk: each path a CSV or a folder of them. Their rows are
    read and checked against a library when it trains or is scored on them."""

    files: tuple[Path, ...]

    def read(self, library: Library) -> Demonstrations:
        """Every sample, checked against `library`'s behaviors (raises DemoError)."""
        from hitabc.learning.samples import load_demos

        return load_demos(self.files, library.data)


def read_demonstrations(paths: Paths) -> DemonstrationFiles:
    """Find the demonstration CSVs of `paths` (raises DemoError for a missing file or an
    empty folder)."""
    from hitabc.learning.samples import demo_files

    return DemonstrationFiles(tuple(demo_files(_paths(paths))))


def _demo_paths(demos: DemonstrationFiles | Paths) -> list[str]:
    return [str(f) for f in demos.files] if isinstance(demos, DemonstrationFiles) else _paths(demos)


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
        data: LibraryData,
        *,
        catalog: Catalog | None = None,
        warnings: tuple[Any, ...] = (),
        skipped: tuple[tuple[str, str], ...] = (),
    ) -> None:
        #: The typed library (hitabc.library.LibraryData).
        self.data = data
        self.catalog = catalog or Catalog.builtin()
        #: Warnings of the check that compiled it (none for a loaded file).
        self.warnings = warnings
        #: (file, behavior) of the demonstrations training left out (skip_unknown=True).
        self.skipped = skipped

    def __repr__(self) -> str:
        return f"<hitabc.Library {self.kind}: {len(self.behaviors)} behaviors>"

    @property
    def kind(self) -> str:
        """'compiled' or 'trained'."""
        return self.data.kind

    @property
    def behaviors(self) -> list[str]:
        """Every behavior name, sorted."""
        return sorted(self.data.behaviors)

    @property
    def entries(self) -> list[str]:
        """The behaviors that can be run, sorted."""
        return sorted(self.data.entries)

    def train(
        self,
        demos: DemonstrationFiles | Paths,
        *,
        learner: str = "tree",
        max_depth: int | None = None,
        min_samples_leaf: int = 1,
        k: int = 1,
        prune: float | None = None,
        seed: int = 0,
        skip_unknown: bool = False,
        progress: Callable[[int, int, str], None] | None = None,
    ) -> Library:
        """A new, trained library: one classifier per (behavior, state) with samples
        (docs/learning.md). This library is left as it is. `prune`: C4.5's pruning at this
        confidence (a behavior's own `learner` line wins); `skip_unknown`: leave out the
        files of behaviors this library lacks (listed in the result's `skipped`);
        `progress(done, total, label)` is called after each slot."""
        from hitabc.learning.train import train_library

        skipped: list[tuple[str, str]] = []
        trained = train_library(
            self.data,
            _demo_paths(demos),
            learner,
            max_depth=max_depth,
            min_samples_leaf=min_samples_leaf,
            k=k,
            prune=prune,
            seed=seed,
            progress=progress,
            skip_unknown=skip_unknown,
            skipped=skipped,
        )
        return Library(trained, catalog=self.catalog, skipped=tuple(skipped))

    def score(self, demos: DemonstrationFiles | Paths) -> Score:
        """How many held-out samples the transitions reproduce, per behavior and state."""
        from hitabc.learning.score import score_library

        return score_library(self.data, _demo_paths(demos))

    def explain(self, behavior: str | Sequence[str] | None = None) -> str:
        """Each state's transition as if/else rules, for one behavior, several, or all."""
        from hitabc.learning.explain import explain as explain_behavior

        names = [behavior] if isinstance(behavior, str) else list(behavior or self.behaviors)
        return "\n".join(explain_behavior(self.data, name) for name in names)

    def render(self, behavior: str | None = None, *, hierarchy: bool = False) -> str:
        """Graphviz DOT of one HFA, or of the hierarchy (under `behavior`, or all of it)."""
        from hitabc.render import render_behavior, render_hierarchy

        if hierarchy:
            return render_hierarchy(self.data, behavior)
        if behavior is None:
            raise ValueError("name the behavior to draw, or pass hierarchy=True")
        return render_behavior(self.data, behavior)

    def tree(self, behavior: str | None = None) -> str:
        """The behavior hierarchy as an indented text tree."""
        from hitabc.render import render_tree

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
        import numpy as np

        from hitabc.runtime.program import RuntimeProgram
        from hitabc.runtime.simulate import simulate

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
        from hitabc.library import dumps

        return dumps(self.data)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the library file atomically ('-': stdout): a failure never leaves half a
        file."""
        from hitabc.library import save_library

        save_library(self.data, os.fspath(path))
