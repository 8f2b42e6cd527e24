"""`hitabc studio` and `hitabc view`: the trainer's workbench in the browser (docs/studio.md)."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

if TYPE_CHECKING:
    from hitabc.studio.server import Studio

from hitabc.cli.app import INPUT, cli, command, library_from, primitives_option
from hitabc.cli.types import agent_counts as _counts
from hitabc.core.errors import UsageError


def _open_browser(url: str) -> None:
    import webbrowser

    with contextlib.suppress(webbrowser.Error):
        webbrowser.open(url)


def _serve(studio: Studio, port: int, no_browser: bool, what: str) -> None:
    from hitabc.studio.server import HOST, PortBusy, bind, new_token, serve

    try:
        sock = bind(port)
    except PortBusy as e:
        click.echo(f"hitabc: error: {e}", err=True)
        click.get_current_context().exit(1)
    token = new_token()
    url = f"http://{HOST}:{sock.getsockname()[1]}/?token={token}"
    click.echo(f"{what} at {url}")
    click.echo("press Ctrl-C to stop", err=True)
    sys.stdout.flush()
    if not no_browser:
        _open_browser(url)
    try:
        serve(studio, sock, token)
    except KeyboardInterrupt:
        pass  # Ctrl-C: uvicorn has shut down; a clean stop
    finally:
        sock.close()
    click.echo("studio stopped", err=True)


@cli.command()
@click.argument("specs", nargs=-1, type=INPUT)
@click.option(
    "--library",
    "library_path",
    type=INPUT,
    default=None,
    help="A trained library to watch run, without training (no SPEC needed).",
)
@click.option(
    "--scenario",
    "--entry",
    "-e",
    "entry",
    default=None,
    metavar="NAME",
    help="A scenario of the spec, laid out in its world (e.g. Forage), or an entry "
    "behavior, in the paper's world (e.g. GoHome).",
)
@click.option(
    "--agents",
    default="",
    metavar="GROUP=N,...",
    callback=_counts,
    help="Agents per group, e.g. Mid=3 (for a behavior of basic agents, a count).",
)
@click.option(
    "--train",
    "-b",
    "behavior",
    default=None,
    metavar="NAME",
    help="The behavior to train (it can be picked in the page too).",
)
@click.option(
    "--demos",
    "demos",
    default=None,
    type=click.Path(),
    help="Folder of demonstration CSVs to load and save into (default: the "
    "first spec's demos/ folder).",
)
@click.option("--seed", default=0, show_default=True, help="Seed of the first placement.")
@click.option(
    "--before/--no-before",
    default=True,
    show_default=True,
    help="With each switch of training mode, also record the tick before it, as "
    "`hitabc demonstrate --before` does.",
)
@click.option(
    "--port",
    default=8765,
    show_default=True,
    type=click.IntRange(0, 65535),
    help="Port on 127.0.0.1 (0: any free port).",
)
@click.option("--no-browser", is_flag=True, help="Print the URL, do not open a browser.")
@primitives_option
@command
def studio(
    specs: tuple[str, ...],
    library_path: str | None,
    entry: str | None,
    agents: dict[str, int],
    behavior: str | None,
    demos: str | None,
    seed: int,
    before: bool,
    port: int,
    no_browser: bool,
    primitives: tuple[str, ...],
) -> None:
    """Demonstrate, train, test and correct a behavior of SPEC in the browser.

    The studio serves a page on 127.0.0.1 only, behind a token printed in its URL."""
    from hitabc.api import compile as compile_specs
    from hitabc.studio.server import Studio
    from hitabc.studio.session import StudioSession, load_session_demos, scenario_and_entry

    if not specs and not library_path:
        raise UsageError("give a SPEC to train, or --library LIB to watch")
    if specs and library_path:
        raise UsageError("give either SPECs to train or --library LIB to watch, not both")
    watch = library_path is not None
    if library_path is not None:
        library = library_from(library_path, primitives).data
    else:
        library = compile_specs(list(specs), primitives=primitives).data
    scenario, entry = scenario_and_entry(library, entry, behavior)
    loaded = None
    folder = None
    if not watch:
        folder = demos or str(Path(specs[0]).parent / "demos")
        loaded = load_session_demos([folder], library)
    session = StudioSession(
        library,
        entry,
        agents or {},
        behavior=behavior,
        demos=loaded,
        demos_dir=folder,
        seed=seed,
        before=before,
        watch=watch,
        scenario=scenario,
    )
    if not watch and loaded is not None and loaded.samples:
        click.echo(
            f"loaded {sum(map(len, loaded.samples.values()))} samples from {folder}", err=True
        )
    _serve(Studio(session), port, no_browser, "hitabc studio")


@cli.command()
@click.argument("trace", type=INPUT)
@click.option("--port", default=8765, show_default=True, type=click.IntRange(0, 65535))
@click.option("--no-browser", is_flag=True, help="Print the URL, do not open a browser.")
@command
def view(trace: str, port: int, no_browser: bool) -> None:
    """Replay a `hitabc run --trace` file in the studio's page, with a scrubber."""
    from hitabc.studio.server import Studio
    from hitabc.studio.session import Replay

    _serve(Studio(replay=Replay(trace)), port, no_browser, "hitabc view")
