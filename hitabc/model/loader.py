"""Reading a spec and everything it includes, in dependency order, into one Program."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Mapping, MutableMapping
from pathlib import Path
from typing import Any

from hitabc.core.catalog import Catalog
from hitabc.core.errors import Diagnostic, SourceError, Span
from hitabc.core.inputs import SPEC as SPEC_CAP
from hitabc.core.inputs import InputError, read_input
from hitabc.model.program import Program
from hitabc.syntax import ast, decode_source, parse_source

MAX_INCLUDE_DEPTH = 32


class _Loader:
    def __init__(
        self,
        catalog: Catalog,
        overlay: Mapping[str, str] | None = None,
        parsed: MutableMapping[tuple[str, str], ast.SourceFile] | None = None,
    ) -> None:
        self.program = Program(catalog)
        #: Texts that stand in for files on disk, by resolved path (an editor's open buffers).
        self.overlay = overlay or {}
        #: Files parsed before, by (display path, text): a server checking again after an
        #: edit parses only the file that changed. The parsed files are never modified.
        self.parsed = parsed
        self.diagnostics: list[Diagnostic] = []
        self.sources: dict[str, str] = {}
        self._loaded: set[Path] = set()
        self._stack: list[Path] = []

    def load(self, display: str, use: ast.Use | None, depth: int) -> None:
        try:
            # realpath, not Path.resolve: a symlink loop is then a file error when opened,
            # not a RuntimeError here.
            real = Path(os.path.realpath(display)) if display != "-" else Path("-")
        except (OSError, ValueError) as e:  # ValueError: a NUL character in the path
            self._error(
                "E006" if use is None else "E010",
                f"cannot read '{display}': {e}",
                use.span if use else Span(display, 0, 0),
            )
            return
        if real in self._stack:
            assert use is not None
            chain = " -> ".join(p.name for p in [*self._stack[self._stack.index(real) :], real])
            self._error("E011", f"include cycle: {chain}", use.span)
            return
        if real in self._loaded:
            return
        if depth > MAX_INCLUDE_DEPTH:
            assert use is not None
            self._error("E033", f"includes nested deeper than {MAX_INCLUDE_DEPTH}", use.span)
            return
        data = self._read(real, display, use)
        if data is None:
            return
        self._loaded.add(real)
        try:
            text = decode_source(data, display)
            self.sources[display] = text
            src = self.parsed.get((display, text)) if self.parsed is not None else None
            if src is None:
                src = parse_source(text, display)
                if self.parsed is not None:
                    self.parsed[(display, text)] = src
        except SourceError as e:
            self.diagnostics.extend(e.diagnostics)
            return
        self._stack.append(real)
        for u in src.uses:
            self.load(
                os.path.normpath(os.path.join(os.path.dirname(display), u.path)), u, depth + 1
            )
        self._stack.pop()
        self.program.files.append(src)

    def _read(self, real: Path, display: str, use: ast.Use | None) -> bytes | None:
        buffer = self.overlay.get(str(real))
        if buffer is not None:
            return buffer.encode("utf-8")
        span = use.span if use else Span(display, 0, 0)
        code = "E006" if use is None else "E010"
        if use is not None and not os.path.lexists(display):
            self._error(
                "E010", f"included file '{use.path}' not found", span, hint=f"looked for {display}"
            )
            return None
        try:
            # At most one byte over the limit: decode_source reports E004, and a device
            # that never ends (/dev/zero) cannot exhaust memory.
            return read_input(display, SPEC_CAP, use.span if use else None, code, use is None)
        except InputError as e:
            self.diagnostics.extend(e.diagnostics)
        return None

    def _error(self, code: str, message: str, span: Span, hint: str = "") -> None:
        self.diagnostics.append(Diagnostic(code, message, span, hint=hint))


def register_declarations(program: Program) -> list[Diagnostic]:
    """Fill the program's symbol tables; report names defined twice (E016)."""
    diags: list[Diagnostic] = []
    seen: dict[str, ast.Name] = {}
    tables: dict[type, dict[str, Any]] = {
        ast.AgentDecl: program.agents,
        ast.TargetDecl: program.targets,
        ast.BehaviorDecl: program.hfas,
        ast.AliasDecl: program.aliases,
        ast.ControllerDecl: program.controllers,
        ast.JointDecl: program.joints,
        ast.GroupFeatureDecl: program.group_features,
    }
    overlays: list[ast.TransitionsFor] = []
    scenarios: dict[str, ast.Name] = {}
    for src in program.files:
        for decl in src.decls:
            if isinstance(decl, ast.TransitionsFor):
                overlays.append(decl)
                continue
            name = decl.name
            is_scenario = isinstance(decl, ast.ScenarioDecl)
            first = (scenarios if is_scenario else seen).get(name.text)
            if first is not None:
                diags.append(
                    Diagnostic(
                        "E016",
                        f"{'scenario ' if is_scenario else ''}'{name.text}' is already defined",
                        name.span,
                        hint=f"first defined at {first.span}",
                        related=(("first", first.span),),
                    )
                )
                continue
            if isinstance(decl, ast.ScenarioDecl):
                scenarios[name.text] = name
                program.scenarios[name.text] = decl
                continue
            seen[name.text] = name
            tables[type(decl)][name.text] = decl
    return diags + attach_transitions(program, overlays)


def attach_transitions(program: Program, overlays: list[ast.TransitionsFor]) -> list[Diagnostic]:
    """Give each behavior named by a `transitions for` block that block's rules."""
    diags: list[Diagnostic] = []
    for t in overlays:
        b = program.hfas.get(t.name.text)
        if b is None:
            from hitabc.core.names import did_you_mean

            diags.append(
                Diagnostic(
                    "E012",
                    f"transitions for unknown behavior '{t.name}'"
                    + did_you_mean(t.name.text, program.hfas),
                    t.name.span,
                )
            )
        elif b.has_transitions:
            diags.append(
                Diagnostic(
                    "E016",
                    f"behavior '{t.name}' already has transitions",
                    t.name.span,
                    hint=f"they are declared in {b.span.file}",
                )
            )
        else:
            program.hfas[t.name.text] = dataclasses.replace(b, rules=t.rules, has_transitions=True)
    return diags


def load_program(
    paths: Iterable[str],
    catalog: Catalog | None = None,
    overlay: Mapping[str, str] | None = None,
    parsed: MutableMapping[tuple[str, str], ast.SourceFile] | None = None,
) -> tuple[Program, list[Diagnostic], dict[str, str]]:
    """Load the given root files and their includes. Returns the program, the diagnostics of
    reading, parsing and registration, and the source text of every file (for carets).
    `overlay` maps resolved paths to texts read instead of those files (unsaved buffers);
    `parsed`, if given, keeps the files parsed for the next call (see _Loader)."""
    loader = _Loader(catalog or Catalog.builtin(), overlay, parsed)
    roots = list(paths)
    for path in roots:
        loader.load(os.path.normpath(path), None, 0)
    loader.program.root_files = {os.path.normpath(p) for p in roots}
    diags = loader.diagnostics + register_declarations(loader.program)
    return loader.program, diags, loader.sources


def load_text(text: str, path: str = "<string>", catalog: Catalog | None = None) -> Program:
    """Parse and register a single self-contained source text (no includes). For tests."""
    program = Program(catalog or Catalog.builtin())
    program.files.append(parse_source(text, path))
    program.root_files = {path}
    diags = register_declarations(program)
    if diags:
        from hitabc.core.errors import SpecError

        raise SpecError(diags)
    return program
