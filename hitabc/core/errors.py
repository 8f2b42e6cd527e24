"""Diagnostics and the one exception root of hitabc: every error carries a stable code, a
message naming the element, and the source span it points at."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field


@dataclass(frozen=True, order=True)
class Span:
    """A region of a source file; lines and columns are 1-based, end exclusive."""

    file: str
    line: int
    col: int
    end_line: int = 0
    end_col: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


NO_SPAN = Span("<none>", 0, 0)


class Severity(enum.Enum):
    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True)
class Diagnostic:
    """One finding: `file:line:col: error[E012]: message`, with an optional hint."""

    code: str
    message: str
    span: Span
    severity: Severity = Severity.ERROR
    hint: str = ""
    related: tuple[tuple[str, Span], ...] = field(default=())

    @property
    def is_error(self) -> bool:
        return self.severity is Severity.ERROR

    def sort_key(self) -> tuple[str, int, int, str]:
        return (self.span.file, self.span.line, self.span.col, self.code)

    def headline(self) -> str:
        where = self.span.file if self.span.line == 0 else str(self.span)
        prefix = "hitabc" if self.span is NO_SPAN or self.span.file == NO_SPAN.file else where
        return f"{prefix}: {self.severity.value}[{self.code}]: {self.message}"

    def to_json(self) -> dict[str, object]:
        return {
            "code": self.code,
            "severity": self.severity.value,
            "message": self.message,
            "file": self.span.file,
            "line": self.span.line,
            "column": self.span.col,
            "end_line": self.span.end_line,
            "end_column": self.span.end_col,
            "hint": self.hint,
        }


class HitabError(Exception):
    """Root of every error hitabc raises on purpose. Holds one or more diagnostics; a plain
    message becomes one diagnostic with the class's code and no position."""

    default_code = "E070"

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic | str) -> None:
        if isinstance(diagnostics, str):
            diagnostics = Diagnostic(self.default_code, diagnostics, NO_SPAN)
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics: list[Diagnostic] = sorted(diagnostics, key=Diagnostic.sort_key)
        super().__init__("\n".join(d.headline() for d in self.diagnostics))


class SourceError(HitabError):
    """A spec could not be read or parsed (syntax phase)."""

    default_code = "E006"


class SpecError(HitabError):
    """A spec parsed but is not valid (model and validation phase)."""


class CompileError(HitabError):
    """Parameters could not be bound or conflict (compile phase)."""

    default_code = "E043"


class LibraryError(HitabError):
    """A compiled or trained library file is unreadable, of an unknown version, or malformed."""

    default_code = "E050"


class DemoError(HitabError):
    """A demonstration CSV does not match the library it trains."""


class RunError(HitabError):
    """A run could not be set up (bad agent counts, unknown behavior, ...)."""


class UsageError(HitabError):
    """A command-line argument is wrong in a way click cannot see."""

    default_code = "E071"
