"""The commands over specs and libraries: validate, compile, render, tree, train, explain,
score. Each imports what it uses when it runs: `hitabc --help` and `hitabc validate` load
neither the compiler nor the libraries of learning and drawing (benchmarks/startup.py)."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

import click

from hitabc.cli.app import (
    EXIT_ERRORS,
    EXIT_OK,
    INPUT,
    OUTPUT,
    cli,
    command,
    echo_json,
    json_option,
    library_from,
    primitives_option,
)
from hitabc.cli.terminal import echo_diagnostics, on_terminal
from hitabc.cli.types import LEAF_SAMPLES, NEIGHBOURS, SEED, TREE_DEPTH, demos_option
from hitabc.core.diagnostics import render_json, render_text
from hitabc.core.fileio import is_stdout

if TYPE_CHECKING:
    from hitabc.api import Library


@cli.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=True))
@json_option
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["text", "json"]),
    default="text",
    hidden=True,  # the older spelling of --json
    help="Diagnostics as text (default) or JSON on stdout.",
)
@click.option("--werror", is_flag=True, help="Treat warnings as errors.")
@primitives_option
@command
def validate(
    files: tuple[str, ...], as_json: bool, fmt: str, werror: bool, primitives: tuple[str, ...]
) -> None:
    """Check .hitab FILES and report every error and warning."""
    from hitabc.api import validate as check

    result = check(files, primitives=primitives)
    failed = bool(result.errors) or (werror and bool(result.diagnostics))
    if as_json or fmt == "json":
        click.echo(render_json(result.diagnostics))
    elif result.diagnostics:
        echo_diagnostics(render_text(result.diagnostics, result.sources))
    else:
        click.echo(f"{', '.join(files)}: ok")
    click.get_current_context().exit(EXIT_ERRORS if failed else EXIT_OK)


@cli.command("compile")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=True))
@click.option(
    "-o",
    "--output",
    required=True,
    type=OUTPUT,
    help="Library file to write (JSON; replaced atomically; '-': stdout).",
)
@click.option(
    "--entry",
    "entries",
    multiple=True,
    metavar="NAME",
    help="Compile this behavior as an entry point (repeatable); default: every "
    "behavior that takes no arguments.",
)
@json_option
@primitives_option
@command
def compile_command(
    files: tuple[str, ...],
    output: str,
    entries: tuple[str, ...],
    as_json: bool,
    primitives: tuple[str, ...],
) -> None:
    """Check and compile .hitab FILES into a library for the trainer and the runtime."""
    from hitabc.api import compile as compile_specs

    if as_json and is_stdout(output):
        raise click.UsageError("--json and -o - both write to stdout; choose one")
    compiled = compile_specs(files, entries=entries or None, primitives=primitives)
    compiled.save(output)
    library = compiled.data
    warnings = len(compiled.warnings)
    note = f"; {warnings} warning(s), see 'hitabc validate'" if warnings else ""
    used = library.targets_used
    if as_json:
        echo_json(
            {
                "output": output,
                "behaviors": len(library.behaviors),
                "instances": len(library.instances),
                "targets_used": list(used),
                "warnings": warnings,
            }
        )
        return
    click.echo(
        f"{output}: {len(library.behaviors)} behaviors, "
        f"{len(library.instances)} instances; targets used: "
        f"{', '.join(used) or 'none'}{note}",
        err=is_stdout(output),  # the library itself is on stdout
    )


@cli.command()
@click.argument("source", type=click.Path(dir_okay=True))
@click.option(
    "--behavior",
    "-b",
    metavar="NAME",
    help="The behavior to draw: an entry, behavior or instance name.",
)
@click.option(
    "--hierarchy",
    "whole",
    is_flag=True,
    help="Draw the hierarchy (under --behavior, or all of it) instead of one HFA.",
)
@click.option(
    "-o", "--output", type=OUTPUT, help="File to write, atomically (default, or '-': stdout)."
)
@click.option(
    "--format",
    "out_format",
    type=click.Choice(["dot", "svg", "png"]),
    help="Output format (default: the -o suffix if .svg or .png, else dot). svg and "
    "png need Graphviz's 'dot' program.",
)
@primitives_option
@command
def render(
    source: str,
    behavior: str | None,
    whole: bool,
    output: str | None,
    out_format: str | None,
    primitives: tuple[str, ...],
) -> None:
    """Draw an HFA of SOURCE (a .hitab spec or a library .json) with Graphviz."""
    if behavior is None and not whole:
        raise click.UsageError("name the HFA to draw with --behavior NAME, or give --hierarchy")
    if output == "-":  # the usual name of stdout, not a file called '-'
        output = None
    suffix = output.rsplit(".", 1)[-1].lower() if output and "." in output else ""
    fmt = out_format or (suffix if suffix in ("svg", "png") else "dot")
    if fmt == "png" and output is None:
        raise click.UsageError("png output needs -o FILE")
    from hitabc.api import GraphvizError, image
    from hitabc.core.fileio import atomic_open

    library = library_from(source, primitives)
    text = library.render(behavior, hierarchy=True) if whole else library.render(behavior or "")
    try:
        data = text.encode("utf-8") if fmt == "dot" else image(text, fmt)
    except GraphvizError as e:
        raise click.ClickException(str(e)) from None
    if output is None:
        click.echo(data.decode("utf-8"), nl=False)
        return
    with atomic_open(output, "wb") as fh:
        fh.write(data)


@cli.command()
@click.argument("source", type=click.Path(dir_okay=True))
@click.option(
    "--behavior",
    "-b",
    metavar="NAME",
    help="Start at this behavior (default: every behavior nothing else runs).",
)
@primitives_option
@command
def tree(source: str, behavior: str | None, primitives: tuple[str, ...]) -> None:
    """Print the behavior hierarchy of SOURCE (a .hitab spec or a library .json) as a tree."""
    click.echo(library_from(source, primitives).tree(behavior), nl=False)


# ---- end of compile, render, tree ----------------------------------------------------------


# ---- train, explain ----------------------------------------------------------------------
#: More slots than this and `train` shows a progress bar on stderr.
PROGRESS_MIN_SLOTS = 20


class _TrainProgress:
    """A click progress bar on stderr, opened at the first slot when there are many."""

    def __init__(self) -> None:
        self.bar: Any = None

    def __call__(self, done: int, total: int, label: str) -> None:
        if total <= PROGRESS_MIN_SLOTS or not on_terminal():
            return
        if self.bar is None:
            self.bar = click.progressbar(length=total, label="training", file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def _train_report(library: Library, output: str) -> None:
    from hitabc.api.training import training_report

    report_err = is_stdout(output)  # the library itself is on stdout
    report = training_report(library)
    samples, learner = report.samples, report.learner
    for behavior, per_state in samples.items():
        counts = ", ".join(f"{s} {n}" for s, n in per_state.items())
        click.echo(f"{behavior}: {sum(per_state.values())} samples ({counts})", err=report_err)
    for behavior, states in report.replaced.items():
        click.echo(
            f"note: {behavior}: trained transitions replace the authored ones of "
            f"{', '.join(states)}",
            err=True,
        )
    for behavior, states in report.untrained.items():
        if behavior in samples:
            click.echo(
                f"warning: {behavior}: no samples for {', '.join(states)}; "
                "they stay put at run time",
                err=True,
            )
    idle = report.idle
    if idle:
        click.echo(
            f"warning: no samples for {len(idle)} behavior(s), whose states stay put at "
            f"run time: {', '.join(idle)}",
            err=True,
        )
    click.echo(
        f"{output}: {report.trained_states} state(s) of {len(samples)} behavior(s) trained "
        f"by {learner}",
        err=report_err,
    )


@cli.command()
@click.argument("source", type=INPUT)
@demos_option("Directory of demonstration CSVs (*.csv), or one CSV file; repeatable.")
@click.option(
    "-o",
    "--output",
    required=True,
    type=OUTPUT,
    help="Trained library to write (JSON; replaced atomically; '-': stdout).",
)
@click.option(
    "--learner",
    type=click.Choice(["tree", "knn"]),
    default="tree",
    show_default=True,
    help="Decision tree (entropy splits) or k-nearest neighbours.",
)
@click.option(
    "--max-depth",
    type=TREE_DEPTH,
    default=None,
    help="tree: deepest split (default: grow until every leaf is pure).",
)
@click.option(
    "--min-samples-leaf",
    type=LEAF_SAMPLES,
    default=1,
    show_default=True,
    help="tree: fewest samples in a leaf.",
)
@click.option(
    "--k",
    "k",
    type=NEIGHBOURS,
    default=1,
    show_default=True,
    help="knn: neighbours that vote.",
)
@click.option(
    "--prune",
    type=click.FloatRange(min=0.0, max=1.0, min_open=True, max_open=True),
    default=None,
    metavar="CF",
    help="tree: prune as C4.5 does, at confidence factor CF (C4.5's default 0.25; smaller "
    "prunes more). A behavior's own 'learner tree(prune: CF)' line wins.",
)
@click.option(
    "--seed",
    type=SEED,
    default=0,
    show_default=True,
    help="Seed of the learner's tie-breaking: the same seed, the same library.",
)
@click.option(
    "--skip-unknown",
    is_flag=True,
    help="Leave out demonstrations of behaviors the spec lacks (each is named), and train "
    "the rest.",
)
@json_option
@primitives_option
@command
def train(
    source: str,
    demos: tuple[str, ...],
    output: str,
    learner: str,
    max_depth: int | None,
    min_samples_leaf: int,
    k: int,
    prune: float | None,
    seed: int,
    skip_unknown: bool,
    as_json: bool,
    primitives: tuple[str, ...],
) -> None:
    """Learn the transitions of SOURCE (a .hitab spec or a library .json) from demonstrations.

    Every problem of every CSV is reported, and nothing is written unless all are clean."""
    if as_json and is_stdout(output):
        raise click.UsageError("--json and -o - both write to stdout; choose one")
    library = library_from(source, primitives)
    progress = _TrainProgress()
    try:
        trained = library.train(
            demos,
            learner=learner,
            max_depth=max_depth,
            min_samples_leaf=min_samples_leaf,
            k=k,
            prune=prune,
            seed=seed,
            progress=progress,
            skip_unknown=skip_unknown,
        )
    finally:
        progress.close()
    trained.save(output)
    skipped = trained.skipped
    if skipped:
        click.echo(
            f"warning: left out {len(skipped)} file(s) of behaviors the spec lacks: "
            + ", ".join(f"{b} ({f})" for f, b in skipped),
            err=True,
        )
    if as_json:
        _train_json(trained, output, skipped)
        return
    _train_report(trained, output)


def _train_json(trained: Library, output: str, skipped: tuple[tuple[str, str], ...]) -> None:
    from hitabc.api.training import training_report

    report = training_report(trained)
    echo_json(
        {
            "output": output,
            "learner": report.learner,
            "samples": report.samples,
            "untrained": report.untrained,
            "skipped": [{"file": f, "behavior": b} for f, b in skipped],
        }
    )


@cli.command()
@click.argument("library_path", metavar="LIBRARY", type=INPUT)
@click.option(
    "--behavior",
    "-b",
    "behaviors",
    multiple=True,
    metavar="NAME",
    help="The behavior to explain (repeatable; default: every behavior).",
)
@command
def explain(library_path: str, behaviors: tuple[str, ...]) -> None:
    """Print each state's transition of a (trained) LIBRARY as if/else rules."""
    from hitabc.api import load_file

    click.echo(load_file(library_path).explain(behaviors or None), nl=False)


# ---- end of train, explain, score ---------------------------------------------------------------
