"""The `hitabc` command group and what every command shares: error handling, exit codes,
file options, the primitive catalogue. Each command parses its arguments, calls the Python
API (hitabc.api) and prints. Exit codes (docs/cli.md): 0 success, 1 errors in the input, 2 usage, 3 internal
error, 130 interrupted."""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click

from hitabc.cli.terminal import COLOR_CHOICES, echo_diagnostics, survive_any_encoding
from hitabc.core import cache
from hitabc.core.diagnostics import render_json, render_text
from hitabc.core.errors import HitabError
from hitabc.core.version import __version__

if TYPE_CHECKING:
    from hitabc.api import Library

EXIT_OK, EXIT_ERRORS, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
#: 128 + SIGPIPE, what a shell reports for a command whose reader went away.
EXIT_BROKEN_PIPE = 141


def _emit_error(err: HitabError, fmt: str = "text") -> None:
    sources = getattr(err, "sources", {})
    if fmt == "json":
        click.echo(render_json(err.diagnostics))
    else:
        echo_diagnostics(render_text(err.diagnostics, sources))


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
            _emit_error(e, "json" if kwargs.get("as_json") else kwargs.get("fmt", "text"))
            ctx.exit(EXIT_ERRORS)
        except KeyboardInterrupt:
            click.echo("interrupted; no output was replaced", err=True)
            ctx.exit(130)
        except (click.exceptions.Exit, click.ClickException, click.Abort):
            raise
        except BrokenPipeError:  # the reader went away (`| head`): stop quietly, as cat does
            with contextlib.suppress(OSError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            ctx.exit(EXIT_BROKEN_PIPE)
        except OSError as e:  # the system refused (disk full, permissions): not our bug
            if debug:
                traceback.print_exc()
            where = f"{e.filename}: " if e.filename else ""
            click.echo(f"hitabc: error: {where}{e.strerror or e}", err=True)
            ctx.exit(EXIT_ERRORS)
        except Exception as e:  # noqa: BLE001 - the last line of defence for users
            if debug:
                traceback.print_exc()
            click.echo(
                f"hitabc: internal error: {type(e).__name__}: {e}\n"
                "run again with --debug for the traceback, and please report it",
                err=True,
            )
            ctx.exit(EXIT_INTERNAL)

    return wrapper


def library_from(path: str, modules: tuple[str, ...] = ()) -> Library:
    """The library a path names (a spec compiled, or a library file), with these primitive
    modules; the compiler is imported by the commands that use it, when they run."""
    from hitabc.api import load

    return load(path, primitives=modules)


#: Files named on the command line are checked by hitabc, not by click, so that a missing file,
#: a directory or an unwritable place is a diagnostic (exit 1) like any other bad input;
#: click's usage errors (exit 2) are for malformed options.
class _Path(click.Path):
    """A path click leaves alone; an option of this type shows as `kind` in help."""

    def __init__(self, kind: str) -> None:
        super().__init__()
        self.name = kind


INPUT, OUTPUT, FOLDER = _Path("file"), _Path("file"), _Path("directory")

#: One flag for machine-readable output on every command that reports.
json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the report (or the errors) as JSON on stdout."
)


def echo_json(report: object) -> None:
    import json

    click.echo(json.dumps(report, indent=2, sort_keys=True))


primitives_option = click.option(
    "--primitives",
    "primitives",
    multiple=True,
    metavar="MODULE|FILE.py",
    help="Import this Python module, or load this .py file, to register extra primitives "
    "(runs its code).",
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hitabc")
@click.option("--debug", is_flag=True, help="Show Python tracebacks for errors.")
@click.option(
    "--color",
    "color",
    type=click.Choice(COLOR_CHOICES),
    default="auto",
    show_default=True,
    help="Colour diagnostics: on a terminal without NO_COLOR (auto), always or never.",
)
def cli(debug: bool, color: str) -> None:
    """hitabc: write, compile, train and run HiTAB behaviors."""


def main() -> None:
    survive_any_encoding(sys.stdout, sys.stderr)
    cache.KEEP_PARSED_FILES = True  # short runs of unchanged files: keep them parsed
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
