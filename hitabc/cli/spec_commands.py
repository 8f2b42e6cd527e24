"""The commands over specs and libraries: validate, compile, render, tree, train, explain,
score. Each imports what it uses when it runs: `hitabc --help` and `hitabc validate` load
neither the compiler nor the libraries of learning and drawing (benchmarks/startup.py)."""

from __future__ import annotations

import sys
from typing import Any

import click

from hitabc.cli.app import (
    EXIT_ERRORS,
    EXIT_OK,
    INPUT,
    OUTPUT,
    cli,
    command,
    load_catalog,
    primitives_option,
)
from hitabc.core.diagnostics import render_json, render_text


@cli.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=True))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["text", "json"]),
    default="text",
    help="Diagnostics as text (default) or JSON on stdout.",
)
@click.option("--werror", is_flag=True, help="Treat warnings as errors.")
@primitives_option
@command
def validate(files: tuple[str, ...], fmt: str, werror: bool, primitives: tuple[str, ...]) -> None:
    """Check .hitab FILES and report every error and warning."""
    from hitabc.model.check import check

    result = check(files, load_catalog(primitives))
    failed = bool(result.errors) or (werror and bool(result.diagnostics))
    if fmt == "json":
        click.echo(render_json(result.diagnostics))
    elif result.diagnostics:
        click.echo(render_text(result.diagnostics, result.sources), err=True)
    else:
        click.echo(f"{', '.join(files)}: ok")
    click.get_current_context().exit(EXIT_ERRORS if failed else EXIT_OK)


def _library_from(source: str, primitives: tuple[str, ...]) -> dict[str, Any]:
    """A .hitab spec compiled in memory, or a library file as loaded."""
    from hitabc.compiler.pipeline import library_from

    return library_from(source, load_catalog(primitives))


@cli.command("compile")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=True))
@click.option(
    "-o",
    "--output",
    required=True,
    type=OUTPUT,
    help="Library file to write (JSON; replaced atomically).",
)
@click.option(
    "--entry",
    "entries",
    multiple=True,
    metavar="NAME",
    help="Compile this behavior as an entry point (repeatable); default: every "
    "behavior that takes no arguments.",
)
@primitives_option
@command
def compile_command(
    files: tuple[str, ...], output: str, entries: tuple[str, ...], primitives: tuple[str, ...]
) -> None:
    """Check and compile .hitab FILES into a library for the trainer and the runtime."""
    from hitabc.compiler.pipeline import compile_specs
    from hitabc.library import save_library

    library, result = compile_specs(files, load_catalog(primitives), entries)
    save_library(library, output)
    warnings = len(result.diagnostics) - len(result.errors)
    note = f"; {warnings} warning(s), see 'hitabc validate'" if warnings else ""
    used = library["targets_used"]
    click.echo(
        f"{output}: {len(library['behaviors'])} behaviors, "
        f"{len(library['instances'])} instances; targets used: "
        f"{', '.join(used) or 'none'}{note}"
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
    from hitabc.core.fileio import atomic_open
    from hitabc.render import GraphvizError, render_behavior, render_hierarchy, to_image

    library = _library_from(source, primitives)
    text = (
        render_hierarchy(library, behavior) if whole else render_behavior(library, behavior or "")
    )
    try:
        data = text.encode("utf-8") if fmt == "dot" else to_image(text, fmt)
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
    from hitabc.render import render_tree

    click.echo(render_tree(_library_from(source, primitives), behavior), nl=False)


# ---- end of compile, render, tree ----------------------------------------------------------


# ---- train, explain ----------------------------------------------------------------------
#: More slots than this and `train` shows a progress bar on stderr.
PROGRESS_MIN_SLOTS = 20


class _TrainProgress:
    """A click progress bar on stderr, opened at the first slot when there are many."""

    def __init__(self) -> None:
        self.bar: Any = None

    def __call__(self, done: int, total: int, label: str) -> None:
        if total <= PROGRESS_MIN_SLOTS:
            return
        if self.bar is None:
            self.bar = click.progressbar(length=total, label="training", file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def _train_report(library: dict[str, Any], output: str) -> None:
    from hitabc.learning.train import replaced_authored, untrained_states

    for behavior, per_state in library["training"]["samples"].items():
        counts = ", ".join(f"{s} {n}" for s, n in per_state.items())
        click.echo(f"{behavior}: {sum(per_state.values())} samples ({counts})")
    for behavior, states in replaced_authored(library).items():
        click.echo(
            f"note: {behavior}: trained transitions replace the authored ones of "
            f"{', '.join(states)}",
            err=True,
        )
    samples = library["training"]["samples"]
    waiting = untrained_states(library)
    for behavior, states in waiting.items():
        if behavior in samples:
            click.echo(
                f"warning: {behavior}: no samples for {', '.join(states)}; "
                "they stay put at run time",
                err=True,
            )
    idle = [b for b in waiting if b not in samples]
    if idle:
        click.echo(
            f"warning: no samples for {len(idle)} behavior(s), whose states stay put at "
            f"run time: {', '.join(idle)}",
            err=True,
        )
    trained = sum(len(v) for v in library["training"]["samples"].values())
    click.echo(
        f"{output}: {trained} state(s) of {len(library['training']['samples'])} "
        f"behavior(s) trained by {library['training']['learner']}"
    )


@cli.command()
@click.argument("source", type=INPUT)
@click.option(
    "--demos",
    "demos",
    required=True,
    multiple=True,
    type=click.Path(),
    help="Directory of demonstration CSVs (*.csv), or one CSV file; repeatable.",
)
@click.option(
    "-o",
    "--output",
    required=True,
    type=OUTPUT,
    help="Trained library to write (JSON; replaced atomically).",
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
    type=click.IntRange(min=1),
    default=None,
    help="tree: deepest split (default: grow until every leaf is pure).",
)
@click.option(
    "--min-samples-leaf",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="tree: fewest samples in a leaf.",
)
@click.option(
    "--k",
    "k",
    type=click.IntRange(min=1),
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
    type=int,
    default=0,
    show_default=True,
    help="Seed of the learner's tie-breaking: the same seed, the same library.",
)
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
    primitives: tuple[str, ...],
) -> None:
    """Learn the transitions of SOURCE (a .hitab spec or a library .json) from demonstrations.

    Every problem of every CSV is reported, and nothing is written unless all are clean."""
    from hitabc.learning.train import train_library
    from hitabc.library import save_library

    library = _library_from(source, primitives)
    progress = _TrainProgress()
    try:
        trained = train_library(
            library,
            demos,
            learner,
            max_depth=max_depth,
            min_samples_leaf=min_samples_leaf,
            k=k,
            prune=prune,
            seed=seed,
            progress=progress,
        )
    finally:
        progress.close()
    save_library(trained, output)
    _train_report(trained, output)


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
    from hitabc.learning.explain import explain as explain_behavior
    from hitabc.library import load_library

    library = load_library(library_path)
    names = behaviors or tuple(sorted(library["behaviors"]))
    click.echo("\n".join(explain_behavior(library, name) for name in names), nl=False)


@cli.command()
@click.argument("source", type=INPUT)
@click.option(
    "--demos",
    "demos",
    required=True,
    multiple=True,
    type=click.Path(),
    help="Held-out demonstration CSVs: a directory of them or one file; repeatable.",
)
@click.option(
    "--min-accuracy",
    type=click.FloatRange(0.0, 1.0),
    default=None,
    help="Exit 1 when the overall share of reproduced samples is below this.",
)
@click.option(
    "--misses",
    "show_misses",
    is_flag=True,
    help="List every sample whose next state was not reproduced.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the score as JSON on stdout.")
@primitives_option
@command
def score(
    source: str,
    demos: tuple[str, ...],
    min_accuracy: float | None,
    show_misses: bool,
    as_json: bool,
    primitives: tuple[str, ...],
) -> None:
    """Replay held-out demonstrations through the transitions of SOURCE (a trained library,
    or any library or spec) and report the share of samples whose next state it reproduces,
    per behavior and state."""
    import json

    from hitabc.learning.score import score_library

    result = score_library(_library_from(source, primitives), demos)
    if as_json:
        click.echo(json.dumps(result.as_dict(), indent=2, sort_keys=True))
    else:
        click.echo(f"{'behavior':24} {'state':16} {'source':8} {'samples':>7} {'reproduced':>10}")
        for s in result.states:
            click.echo(f"{s.behavior:24} {s.state:16} {s.source:8} {s.total:>7} {s.accuracy:>9.0%}")
            if show_misses:
                for m, got in s.misses:
                    click.echo(
                        f"    {m.file}:{m.line}: {m.state} -> {m.next_state} "
                        f"({m.kind.value}), predicted {got}"
                    )
        click.echo(
            f"overall: {result.right} of {result.total} samples reproduced "
            f"({result.accuracy:.1%}); switches to another state: "
            f"{result.switches_right} of {result.switches}"
        )
    if min_accuracy is not None and result.accuracy < min_accuracy:
        click.echo(
            f"error: accuracy {result.accuracy:.1%} is below --min-accuracy {min_accuracy:.1%}",
            err=True,
        )
        click.get_current_context().exit(EXIT_ERRORS)


# ---- end of train, explain, score ---------------------------------------------------------------
