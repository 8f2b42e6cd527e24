"""`hitabc lsp`: a Language Server Protocol server over stdio (pygls). Every diagnostic comes
from hitabc.check run on the editor's buffers (an open buffer stands in for its file, for
`use` too), so the editor shows exactly what `hitabc validate` prints."""

from __future__ import annotations

import asyncio
import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

from lsprotocol import types as lsp
from pygls.lsp.server import LanguageServer
from pygls.uris import from_fs_path, to_fs_path

from hitabc import __version__
from hitabc.core import cache
from hitabc.core.catalog import Catalog
from hitabc.core.errors import Diagnostic, Severity, Span
from hitabc.editor.assist import KEYWORDS, NAME_RE, completion_items, quick_fixes
from hitabc.editor.index import Key, SymbolIndex, build_index, describe, document_symbols
from hitabc.model.check import CheckResult, check
from hitabc.syntax import ast

#: Seconds a change waits for the next before the buffer is checked again.
DEFAULT_DEBOUNCE = 0.2
#: Parsed files kept between checks (an edited file leaves one per version behind).
PARSE_CACHE_SIZE = 256
#: Most .hitab files of the workspace read for find references and rename.
MAX_WORKSPACE_FILES = 500

_SYMBOL_KIND = {
    "agent": lsp.SymbolKind.Class,
    "controller": lsp.SymbolKind.Class,
    "target": lsp.SymbolKind.Constant,
    "behavior": lsp.SymbolKind.Function,
    "alias": lsp.SymbolKind.Function,
    "joint": lsp.SymbolKind.Function,
    "group feature": lsp.SymbolKind.Property,
    "transitions": lsp.SymbolKind.Event,
    "scenario": lsp.SymbolKind.Module,
}


@dataclass
class Checked:
    """The last check of one root file: its result, index, and the document version."""

    result: CheckResult
    index: SymbolIndex
    version: int | None
    path: str


#: Buffers with no file (`untitled:` URIs), by the path that stands for them.
_UNTITLED: dict[str, str] = {}


def uri_for(path: str) -> str:
    """The URI of a file, or of the buffer with no file that `path` stands for."""
    full = os.path.abspath(path)
    return _UNTITLED.get(full) or from_fs_path(full) or path


def span_range(span: Span) -> lsp.Range:
    """An LSP range (0-based) from a Span (1-based, end exclusive; no end: one character)."""
    line, col = max(span.line - 1, 0), max(span.col - 1, 0)
    if span.end_line <= 0:
        return lsp.Range(lsp.Position(line, col), lsp.Position(line, col + 1))
    return lsp.Range(
        lsp.Position(line, col), lsp.Position(span.end_line - 1, max(span.end_col - 1, 0))
    )


def to_lsp_diagnostic(d: Diagnostic) -> lsp.Diagnostic:
    message = d.message + (f"\nhint: {d.hint}" if d.hint else "")
    related = [
        lsp.DiagnosticRelatedInformation(lsp.Location(uri_for(s.file), span_range(s)), what)
        for what, s in d.related
        if s.line > 0
    ]
    return lsp.Diagnostic(
        range=span_range(d.span),
        message=message,
        code=d.code,
        source="hitabc",
        severity=(
            lsp.DiagnosticSeverity.Error
            if d.severity is Severity.ERROR
            else lsp.DiagnosticSeverity.Warning
        ),
        related_information=related or None,
    )


class HitabLanguageServer(LanguageServer):
    def __init__(self) -> None:
        super().__init__(
            "hitabc", __version__, text_document_sync_kind=lsp.TextDocumentSyncKind.Incremental
        )
        self.catalog = Catalog.builtin()
        self.debounce = DEFAULT_DEBOUNCE
        self.checked: dict[str, Checked] = {}
        self.pending: dict[str, asyncio.Task[None]] = {}
        self.parsed: dict[tuple[str, str], ast.SourceFile] = {}

        #: The last check of each buffer whose own file parsed: what completion reads while
        #: the line being typed does not parse.
        self.parsed_ok: dict[str, Checked] = {}

    # -- checking -------------------------------------------------------------------------
    def base_folder(self) -> str:
        """Where a buffer with no file is taken to be: the first workspace folder, the root
        the client gave, or the server's working folder."""
        for f in self.workspace.folders.values():
            path = to_fs_path(f.uri)
            if path and os.path.isdir(path):
                return path
        root = self.workspace.root_path
        return root if root and os.path.isdir(root) else os.getcwd()

    def path_of(self, uri: str) -> str | None:
        """The file of a buffer; for a buffer with no file (`untitled:Untitled-1`), a path in
        the base folder that stands for it, so that its `use` lines resolve from there."""
        path = to_fs_path(uri)
        if path is not None or ":" not in uri or uri.startswith("file:"):
            return path
        name = uri.split(":", 1)[1].strip("/").replace("/", "_") or "untitled"
        path = os.path.join(self.base_folder(), f"{uri.split(':', 1)[0]}:{name}")
        _UNTITLED[os.path.abspath(path)] = uri
        return path

    def overlay(self) -> dict[str, str]:
        out = {}
        for doc in self.workspace.text_documents.values():
            path = self.path_of(doc.uri)
            if path:
                out[str(Path(path).resolve())] = doc.source
        return out

    def check_path(self, path: str, overlay: dict[str, str]) -> CheckResult:
        """hitabc.model.check, parsing again only the files whose text changed."""
        result = check([path], self.catalog, overlay, self.parsed)
        while len(self.parsed) > PARSE_CACHE_SIZE:
            del self.parsed[next(iter(self.parsed))]
        return result

    def check_uri(self, uri: str) -> Checked | None:
        path = self.path_of(uri)
        if path is None:
            return None
        doc = self.workspace.text_documents.get(uri)
        result = self.check_path(path, self.overlay())
        entry = Checked(
            result,
            build_index(result.program),
            doc.version if doc else None,
            os.path.normpath(path),
        )
        self.checked[uri] = entry
        if any(os.path.normpath(f.path) == entry.path for f in result.program.files):
            self.parsed_ok[uri] = entry
        return entry

    def current(self, uri: str) -> Checked | None:
        """The check of this buffer as it is now (checked again if it changed since)."""
        entry = self.checked.get(uri)
        doc = self.workspace.text_documents.get(uri)
        if entry is None or (doc is not None and entry.version != doc.version):
            task = self.pending.pop(uri, None)
            if task is not None:
                task.cancel()
            entry = self.check_uri(uri)
            if entry is not None:
                self.publish(uri, entry)
        return entry

    def publish(self, uri: str, entry: Checked) -> None:
        mine = [
            to_lsp_diagnostic(d)
            for d in entry.result.diagnostics
            if d.span.file == entry.path or d.span.line == 0 and d.span.file == "<none>"
        ]
        self.text_document_publish_diagnostics(
            lsp.PublishDiagnosticsParams(uri=uri, diagnostics=mine, version=entry.version)
        )

    def recheck(self, uri: str) -> None:
        """Check a buffer, then every other open buffer that reads its file."""
        entry = self.check_uri(uri)
        if entry is None:
            return
        self.publish(uri, entry)
        changed = entry.path
        for other, e in list(self.checked.items()):
            if (
                other != uri
                and other in self.workspace.text_documents
                and (changed in {os.path.normpath(p) for p in e.result.sources})
            ):
                again = self.check_uri(other)
                if again is not None:
                    self.publish(other, again)

    def schedule(self, uri: str) -> None:
        old = self.pending.pop(uri, None)
        if old is not None:
            old.cancel()
        if self.debounce <= 0:
            self.recheck(uri)
            return

        async def later() -> None:
            await asyncio.sleep(self.debounce)
            self.pending.pop(uri, None)
            self.recheck(uri)

        self.pending[uri] = asyncio.get_running_loop().create_task(later())

    # -- lookups across files -------------------------------------------------------------
    def workspace_roots(self) -> list[str]:
        """Every open buffer and every .hitab file of the workspace folders."""
        uris = dict.fromkeys(self.workspace.text_documents)
        folders = [to_fs_path(f.uri) for f in self.workspace.folders.values()]
        if not folders and self.workspace.root_path:
            folders = [self.workspace.root_path]
        count = 0
        for folder in folders:
            if not folder or not os.path.isdir(folder):
                continue
            for path in sorted(Path(folder).rglob("*.hitab")):
                if any(part.startswith(".") or part == "node_modules" for part in path.parts):
                    continue
                uris.setdefault(from_fs_path(str(path)) or "", None)
                count += 1
                if count >= MAX_WORKSPACE_FILES:
                    break
        return [u for u in uris if u]

    def occurrences_everywhere(self, key: Key, uri: str) -> list[tuple[str, Span, bool]]:
        """(uri, span, is_def) of every occurrence of a symbol in any program of the
        workspace; each place once."""
        seen: set[tuple[str, int, int]] = set()
        out: list[tuple[str, Span, bool]] = []
        overlay = self.overlay()
        for root in [uri, *self.workspace_roots()]:
            if root in self.checked and root in self.workspace.text_documents:
                entry = self.current(root)
                index = entry.index if entry else None
            else:
                path = self.path_of(root)
                if path is None:
                    continue
                index = build_index(self.check_path(path, overlay).program)
            if index is None:
                continue
            for occ in index.references(key):
                place = (os.path.abspath(occ.span.file), occ.span.line, occ.span.col)
                if place not in seen:
                    seen.add(place)
                    out.append((uri_for(place[0]), occ.span, occ.is_def))
        return out


server = HitabLanguageServer()


def _position(entry: Checked, pos: lsp.Position) -> tuple[str, int, int]:
    return entry.path, pos.line + 1, pos.character + 1


def _location(span: Span) -> lsp.Location:
    return lsp.Location(uri_for(span.file), span_range(span))


@server.feature(lsp.INITIALIZE)
def initialize(ls: HitabLanguageServer, params: lsp.InitializeParams) -> None:
    options = params.initialization_options
    if isinstance(options, dict) and "debounce" in options:
        with contextlib.suppress(TypeError, ValueError):
            ls.debounce = float(options["debounce"])
    env = os.environ.get("HITABC_LSP_DEBOUNCE")
    if env:
        with contextlib.suppress(ValueError):
            ls.debounce = float(env)


@server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
def did_open(ls: HitabLanguageServer, params: lsp.DidOpenTextDocumentParams) -> None:
    ls.recheck(params.text_document.uri)


@server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
def did_change(ls: HitabLanguageServer, params: lsp.DidChangeTextDocumentParams) -> None:
    ls.schedule(params.text_document.uri)


@server.feature(lsp.TEXT_DOCUMENT_DID_SAVE)
def did_save(ls: HitabLanguageServer, params: lsp.DidSaveTextDocumentParams) -> None:
    ls.recheck(params.text_document.uri)


@server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
def did_close(ls: HitabLanguageServer, params: lsp.DidCloseTextDocumentParams) -> None:
    uri = params.text_document.uri
    task = ls.pending.pop(uri, None)
    if task is not None:
        task.cancel()
    ls.checked.pop(uri, None)
    ls.parsed_ok.pop(uri, None)
    ls.text_document_publish_diagnostics(lsp.PublishDiagnosticsParams(uri=uri, diagnostics=[]))


@server.feature(lsp.TEXT_DOCUMENT_HOVER)
def hover(ls: HitabLanguageServer, params: lsp.HoverParams) -> lsp.Hover | None:
    entry = ls.current(params.text_document.uri)
    if entry is None:
        return None
    occ = entry.index.at(*_position(entry, params.position))
    if occ is None:
        return None
    text = describe(entry.index, occ.key, entry.result.sources, ls.catalog, entry.path)
    return lsp.Hover(lsp.MarkupContent(lsp.MarkupKind.Markdown, text), span_range(occ.span))


@server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
def definition(ls: HitabLanguageServer, params: lsp.DefinitionParams) -> list[lsp.Location]:
    entry = ls.current(params.text_document.uri)
    if entry is None:
        return []
    occ = entry.index.at(*_position(entry, params.position))
    if occ is None:
        return []
    if occ.state_decl is not None:
        return [_location(occ.state_decl)]
    return [_location(d.span) for d in entry.index.definitions(occ.key)]


@server.feature(lsp.TEXT_DOCUMENT_REFERENCES)
def references(ls: HitabLanguageServer, params: lsp.ReferenceParams) -> list[lsp.Location]:
    uri = params.text_document.uri
    entry = ls.current(uri)
    if entry is None:
        return []
    occ = entry.index.at(*_position(entry, params.position))
    if occ is None or occ.key[0] == "builtin":
        return []
    with_decl = params.context.include_declaration
    return [
        lsp.Location(u, span_range(s))
        for u, s, is_def in ls.occurrences_everywhere(occ.key, uri)
        if with_decl or not is_def
    ]


_RENAMABLE = {"global", "param", "state", "group"}


@server.feature(lsp.TEXT_DOCUMENT_PREPARE_RENAME)
def prepare_rename(
    ls: HitabLanguageServer, params: lsp.PrepareRenameParams
) -> lsp.PrepareRenamePlaceholder | None:
    entry = ls.current(params.text_document.uri)
    occ = entry.index.at(*_position(entry, params.position)) if entry else None
    if occ is None or occ.key[0] not in _RENAMABLE:
        return None
    return lsp.PrepareRenamePlaceholder(span_range(occ.span), occ.key[-1])


@server.feature(lsp.TEXT_DOCUMENT_RENAME)
def rename(ls: HitabLanguageServer, params: lsp.RenameParams) -> lsp.WorkspaceEdit | None:
    uri = params.text_document.uri
    entry = ls.current(uri)
    occ = entry.index.at(*_position(entry, params.position)) if entry else None
    if occ is None or occ.key[0] not in _RENAMABLE:
        return None
    new = params.new_name
    if not NAME_RE.match(new) or new in KEYWORDS:
        raise ValueError(
            f"'{new}' is not a name: a letter, then letters, digits or '_', and not a keyword"
        )
    changes: dict[str, list[lsp.TextEdit]] = {}
    for u, span, _ in ls.occurrences_everywhere(occ.key, uri):
        changes.setdefault(u, []).append(lsp.TextEdit(span_range(span), new))
    return lsp.WorkspaceEdit(changes=changes)


@server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
def symbols(ls: HitabLanguageServer, params: lsp.DocumentSymbolParams) -> list[lsp.DocumentSymbol]:
    entry = ls.current(params.text_document.uri)
    if entry is None:
        return []
    out = []
    for src in entry.result.program.files:
        if src.path != entry.path:
            continue
        for name, kind, whole, name_span, children in document_symbols(src):
            out.append(
                lsp.DocumentSymbol(
                    name=name,
                    kind=_SYMBOL_KIND[kind],
                    detail=kind,
                    range=span_range(whole),
                    selection_range=span_range(name_span),
                    children=[
                        lsp.DocumentSymbol(
                            name=c,
                            kind=lsp.SymbolKind.EnumMember,
                            range=span_range(s),
                            selection_range=span_range(s),
                        )
                        for c, s in children
                    ]
                    or None,
                )
            )
    return out


@server.feature(
    lsp.TEXT_DOCUMENT_COMPLETION,
    lsp.CompletionOptions(trigger_characters=["(", ",", " ", ">", '"', ":"]),
)
def completion(ls: HitabLanguageServer, params: lsp.CompletionParams) -> lsp.CompletionList:
    uri, pos = params.text_document.uri, params.position
    entry = ls.current(uri)
    entry = ls.parsed_ok.get(uri, entry)
    doc = ls.workspace.get_text_document(uri)
    lines = doc.lines
    before = "".join(lines[: pos.line]) + (
        lines[pos.line][: pos.character] if pos.line < len(lines) else ""
    )
    path = entry.path if entry else (ls.path_of(uri) or "")
    items = completion_items(
        entry.result if entry else None,
        path,
        pos.line + 1,
        ls.catalog,
        before,
        os.path.dirname(path) if path else ls.base_folder(),
        (pos.line, pos.character),
    )
    return lsp.CompletionList(is_incomplete=False, items=items)


@server.feature(
    lsp.TEXT_DOCUMENT_CODE_ACTION,
    lsp.CodeActionOptions(code_action_kinds=[lsp.CodeActionKind.QuickFix]),
)
def code_actions(ls: HitabLanguageServer, params: lsp.CodeActionParams) -> list[lsp.CodeAction]:
    uri = params.text_document.uri
    entry = ls.current(uri)
    return quick_fixes(entry.result if entry else None, uri, params.context.diagnostics, ls.catalog)


@server.feature(lsp.TEXT_DOCUMENT_FORMATTING)
def formatting(
    ls: HitabLanguageServer, params: lsp.DocumentFormattingParams
) -> list[lsp.TextEdit] | None:
    """The whole buffer in the layout of `hitabc fmt`; nothing while it does not parse."""
    from hitabc.core.errors import SourceError
    from hitabc.editor.fmt import format_text

    doc = ls.workspace.get_text_document(params.text_document.uri)
    try:
        new = format_text(doc.source, doc.path)
    except SourceError:
        return None
    if new == doc.source:
        return []
    end = lsp.Position(len(doc.lines), 0)
    return [lsp.TextEdit(lsp.Range(lsp.Position(0, 0), end), new)]


def serve() -> None:
    """Serve the protocol over stdin and stdout until the client says exit. Buffers change
    with every keystroke: they are parsed in memory (`parsed`), never kept on disk."""
    cache.KEEP_PARSED_FILES = False
    server.start_io()
