"""What the terminal gets: text that survives any encoding (box drawing falls back to ASCII,
other characters to their closest ASCII form or '?'), colour only where it is wanted
(`--color auto|always|never`, NO_COLOR), and progress bars only on a terminal."""

from __future__ import annotations

import codecs
import os
import re
import sys
import unicodedata
from collections.abc import Callable
from typing import IO, Any

import click

#: Drawing characters and their ASCII stand-ins, for an encoding without them (cp1252).
_ASCII = {
    "├": "|",
    "└": "`",
    "│": "|",
    "─": "-",
    "┌": "+",
    "┐": "+",
    "┘": "+",
    "┬": "+",
    "┴": "+",
    "┼": "+",
    "→": "->",
    "←": "<-",
    "×": "x",
    "…": "...",
    "≤": "<=",
    "≥": ">=",
    "≠": "!=",
    "█": "#",
    "░": "-",
    "•": "*",
}
ERRORS = "hitabc-ascii"


def _ascii(char: str) -> str:
    if char in _ASCII:
        return _ASCII[char]
    plain = unicodedata.normalize("NFKD", char).encode("ascii", "ignore").decode("ascii")
    return plain or "?"


def _fallback(err: UnicodeError) -> tuple[str, int]:
    if not isinstance(err, UnicodeEncodeError):
        raise err
    return "".join(_ascii(c) for c in err.object[err.start : err.end]), err.end


codecs.register_error(ERRORS, _fallback)


def survive_any_encoding(*streams: IO[str]) -> None:
    """Let `streams` write any text: what their encoding cannot hold becomes ASCII."""
    for stream in streams:
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors=ERRORS)
            except (ValueError, OSError):  # a stream already written in another way
                continue


# ---- colour -----------------------------------------------------------------------------------
COLOR_CHOICES = ("auto", "always", "never")
_STYLES: tuple[tuple[re.Pattern[str], dict[str, Any]], ...] = (
    (re.compile(r"\berror(\[E\d+\])?:"), {"fg": "red", "bold": True}),
    (re.compile(r"\bwarning(\[W\d+\])?:"), {"fg": "yellow", "bold": True}),
    (re.compile(r"\bnote:"), {"fg": "cyan"}),
    (re.compile(r"= hint:"), {"fg": "cyan"}),
    (re.compile(r"\^~*"), {"fg": "red", "bold": True}),
)


def wants_color(choice: str, stream: IO[str]) -> bool:
    """`always`, `never`, or (auto) a terminal and no NO_COLOR in the environment."""
    if choice == "always":
        return True
    if choice == "never" or os.environ.get("NO_COLOR", ""):
        return False
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def _styler(style: dict[str, Any]) -> Callable[[re.Match[str]], str]:
    return lambda m: click.style(m.group(0), **style)


def paint(text: str) -> str:
    """Diagnostics coloured: error and warning headlines, hints, carets."""
    for pattern, style in _STYLES:
        text = pattern.sub(_styler(style), text)
    return text


def color_choice() -> str:
    """The --color of the running command (auto outside one)."""
    ctx = click.get_current_context(silent=True)
    if ctx is None:
        return "auto"
    return str(ctx.find_root().params.get("color") or "auto")


def echo_diagnostics(text: str, err: bool = True) -> None:
    """Print rendered diagnostics, in colour where wanted."""
    stream = sys.stderr if err else sys.stdout
    colored = wants_color(color_choice(), stream)
    click.echo(paint(text) if colored else text, err=err, color=colored)


def on_terminal(stream: IO[str] | None = None) -> bool:
    """Progress bars and other live output only on a terminal: never into a log file."""
    s = stream or sys.stderr
    isatty = getattr(s, "isatty", None)
    return bool(isatty and isatty())


class DemoProgress:
    """A bar of demonstration rounds on stderr, with the samples recorded so far."""

    def __init__(self, rounds: int) -> None:
        self.samples = 0
        self.bar: Any = click.progressbar(
            length=rounds,
            label="demonstrating",
            file=sys.stderr,
            item_show_func=lambda _: f"{self.samples} samples",
        )
        self.bar.__enter__()

    def __call__(self, rnd: int, samples: int) -> None:
        self.samples = samples
        self.bar.update(1)

    def close(self) -> None:
        self.bar.__exit__(None, None, None)


def run_with_progress(demo: Any, rounds: int) -> None:
    """Record a demonstration (`demo.run`), with a bar of rounds on a terminal only."""
    bar = DemoProgress(rounds) if on_terminal() else None
    try:
        demo.run(bar)
    finally:
        if bar is not None:
            bar.close()
