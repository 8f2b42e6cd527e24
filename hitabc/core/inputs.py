"""Opening the files hitabc reads: only regular files (or '-', standard input, where a command
allows it), read up to a size cap, so that a FIFO, a device that never ends or a symlink loop
is a diagnostic within a moment instead of a hang or an exhausted memory (docs/reliability.md).

The caps have defaults and an environment variable each to raise them."""

from __future__ import annotations

import errno
import os
import stat
import sys
from collections.abc import Callable
from dataclasses import dataclass

from hitabc.core.errors import Diagnostic, HitabError, Span

MIB = 1024 * 1024
_CHUNK = 1 * MIB


@dataclass(frozen=True)
class Cap:
    """The size cap of one kind of input: its default, the variable that overrides it and the
    code of the diagnostic when a file is over it."""

    what: str
    default: int
    variable: str
    code: str

    def limit(self) -> int:
        """The cap in bytes: the variable's value (bytes, or with K, M or G) or the default."""
        raw = os.environ.get(self.variable, "").strip()
        if not raw:
            return self.default
        value = parse_size(raw)
        if value is None:
            raise InputError(
                Diagnostic(
                    "E071",
                    f"{self.variable}={raw!r} is not a size (bytes, or a number with K, M or G)",
                    Span("<environment>", 0, 0),
                )
            )
        return value


SPEC = Cap("spec", 8 * MIB, "HITABC_MAX_SPEC_BYTES", "E004")
LIBRARY = Cap("library", 256 * MIB, "HITABC_MAX_LIBRARY_BYTES", "E050")
DEMONSTRATIONS = Cap("demonstration file", 512 * MIB, "HITABC_MAX_DEMO_BYTES", "E004")

_UNITS = {"": 1, "K": 1024, "M": MIB, "G": 1024 * MIB}


def parse_size(text: str) -> int | None:
    """'1048576', '64M', '2G' -> bytes; None when it is not a size."""
    t = text.strip().upper().removesuffix("IB").removesuffix("B")
    unit = t[-1:] if t[-1:] in _UNITS else ""
    number = t[: len(t) - len(unit)].strip()
    if not number.isdigit():
        return None
    return int(number) * _UNITS[unit]


class InputError(HitabError):
    """An input file that is not a readable regular file, or larger than its cap."""


_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind_of(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _reason(e: OSError) -> str:
    if e.errno == errno.ELOOP:
        return "a loop of symbolic links"
    if e.errno == errno.ENOENT:
        return "no such file"
    return e.strerror or str(e)


def read_input(
    path: str, cap: Cap, span: Span | None = None, code: str = "E006", stdin: bool = False
) -> bytes:
    """The bytes of `path`, at most the cap plus one (so the caller can tell it is over).

    Raises InputError (code `code`, at `span` or the file) for a file that cannot be opened,
    a directory, a FIFO or a device, and (code of the cap) for a file over the cap. '-' is
    standard input when `stdin` is true."""
    where = span or Span(path, 0, 0)
    limit = cap.limit()
    if stdin and path == "-":
        stream = sys.stdin.buffer
        return _read_capped(stream.read, limit, cap, span or Span("-", 1, 1), path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except (OSError, ValueError) as e:  # ValueError: a NUL character in the path
        if isinstance(e, FileNotFoundError):
            raise _problem(code, "no such file", where) from None
        reason = _reason(e) if isinstance(e, OSError) else str(e)
        raise _problem(code, f"cannot read '{path}': {reason}", where) from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise _problem(code, f"'{path}' is a directory", where)
        if not stat.S_ISREG(info.st_mode):
            raise _problem(
                code,
                f"'{path}' is {_kind_of(info.st_mode)}, not a regular file",
                where,
                hint=f"hitabc reads a {cap.what} from a regular file only",
            )
        if info.st_size > limit:
            raise _too_large(cap, limit, span or Span(path, 1, 1), info.st_size)
        os.set_blocking(fd, True)
        return _read_capped(
            lambda size: os.read(fd, size), limit, cap, span or Span(path, 1, 1), path
        )
    finally:
        os.close(fd)


def _read_capped(
    read: Callable[[int], bytes], limit: int, cap: Cap, where: Span, path: str
) -> bytes:
    """At most limit + 1 bytes, chunk by chunk: memory stays bounded whatever the source."""
    chunks: list[bytes] = []
    total = 0
    try:
        while total <= limit:
            chunk = read(min(_CHUNK, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as e:
        raise _problem("E006", f"cannot read '{path}': {_reason(e)}", where) from None
    if total > limit:
        raise _too_large(cap, limit, where)
    return b"".join(chunks)


def _problem(code: str, message: str, where: Span, hint: str = "") -> InputError:
    return InputError(Diagnostic(code, message, where, hint=hint))


def _too_large(cap: Cap, limit: int, where: Span, size: int | None = None) -> InputError:
    size_text = f" ({size} bytes)" if size is not None else ""
    return _problem(
        cap.code,
        f"the {cap.what} is larger than the limit of {limit} bytes{size_text}",
        where,
        hint=f"set {cap.variable} to raise the limit (e.g. {cap.variable}=1G)",
    )
