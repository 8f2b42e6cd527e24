"""The `hitabc` command line: each command parses its arguments, calls one library function
and prints. Exit codes: 0 success, 1 errors in the input, 2 usage, 3 internal error."""

from __future__ import annotations

import functools
import sys
import traceback
from collections.abc import Callable
from typing import Any

import click

from . import __version__
from .catalog import Catalog
from .check import check
from .diagnostics import render_json, render_text
from .errors import HitabError

EXIT_OK, EXIT_ERRORS, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3


def _emit_error(err: HitabError, fmt: str = "text") -> None:
    sources = getattr(err, "sources", {})
    if fmt == "json":
        click.echo(render_json(err.diagnostics))
    else:
        click.echo(render_text(err.diagnostics, sources), err=True)


def command(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a command so our errors print as diagnostics and nothing else shows a traceback
    unless --debug was given."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        ctx = click.get_current_context()
        debug = ctx.find_root().params.get("debug", False)
        try:
            return fn(*args, **kwargs)
        except HitabError as e:
            if debug:
                traceback.print_exc()
            _emit_error(e, kwargs.get("fmt", "text"))
            ctx.exit(EXIT_ERRORS)
        except KeyboardInterrupt:
            click.echo("interrupted; no output was replaced", err=True)
            ctx.exit(130)
        except (click.exceptions.Exit, click.ClickException, click.Abort):
            raise
        except Exception as e:  # noqa: BLE001 - the last line of defence for users
            if debug:
                traceback.print_exc()
            click.echo(f"hitabc: internal error: {type(e).__name__}: {e}\n"
                       "run again with --debug for the traceback, and please report it",
                       err=True)
            ctx.exit(EXIT_INTERNAL)

    return wrapper


def load_catalog(modules: tuple[str, ...]) -> Catalog:
    catalog = Catalog.builtin()
    if modules:
        from .runtime.primitives import load_user_module  # only when the user names one

        for name in modules:
            for spec in load_user_module(name):
                catalog.add(spec)
    return catalog


primitives_option = click.option(
    "--primitives", "primitives", multiple=True, metavar="MODULE",
    help="Import this Python module to register extra primitives (runs its code).")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hitabc")
@click.option("--debug", is_flag=True, help="Show Python tracebacks for errors.")
def cli(debug: bool) -> None:
    """hitabc: write, compile, train and run HiTAB behaviors."""


@cli.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=True))
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text",
              help="Diagnostics as text (default) or JSON on stdout.")
@click.option("--werror", is_flag=True, help="Treat warnings as errors.")
@primitives_option
@command
def validate(files: tuple[str, ...], fmt: str, werror: bool,
             primitives: tuple[str, ...]) -> None:
    """Check .hitab FILES and report every error and warning."""
    result = check(files, load_catalog(primitives))
    failed = bool(result.errors) or (werror and bool(result.diagnostics))
    if fmt == "json":
        click.echo(render_json(result.diagnostics))
    elif result.diagnostics:
        click.echo(render_text(result.diagnostics, result.sources), err=True)
    else:
        click.echo(f"{', '.join(files)}: ok")
    click.get_current_context().exit(EXIT_ERRORS if failed else EXIT_OK)


def main() -> None:
    try:
        rv = cli.main(standalone_mode=False)
        sys.exit(rv if isinstance(rv, int) else EXIT_OK)
    except click.UsageError as e:
        e.show()
        sys.exit(EXIT_USAGE)
    except click.ClickException as e:
        e.show()
        sys.exit(EXIT_ERRORS)
    except click.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)


if __name__ == "__main__":
    main()
