"""What the language server offers as you type: completions, and quick fixes for the
diagnostics that say how to mend them."""

from __future__ import annotations

import os
import re
from collections.abc import Sequence

from lsprotocol import types as lsp
from pygls.uris import from_fs_path

from hitabc.core.catalog import Catalog, PrimitiveKind
from hitabc.editor.complete import Scope, context_items
from hitabc.editor.index import signature
from hitabc.model.check import CheckResult
from hitabc.model.program import Program
from hitabc.syntax import ast

KEYWORDS = (
    "hitab",
    "use",
    "agent",
    "atomic",
    "feature",
    "target",
    "marker",
    "self",
    "associated",
    "closest",
    "second_closest",
    "group",
    "my",
    "parent",
    "grandparent",
    "extends",
    "behavior",
    "for",
    "states",
    "features",
    "reads",
    "start",
    "transitions",
    "when",
    "controller",
    "joint",
    "on",
    "requires",
    "all",
    "and",
    "or",
    "not",
    "true",
    "false",
)
NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_DID_YOU_MEAN = re.compile(r"\(did you mean '([A-Za-z][A-Za-z0-9_]*)'\?\)")
_ADD_TO_AGENT = re.compile(
    r"add '([A-Za-z][A-Za-z0-9_]*)' to the '(atomic|feature)' line of "
    r"agent ([A-Za-z][A-Za-z0-9_]*)"
)
_KIND_OF_KEY = {
    "param": lsp.CompletionItemKind.Variable,
    "state": lsp.CompletionItemKind.EnumMember,
}


def completion_items(
    result: CheckResult | None,
    path: str,
    line: int,
    catalog: Catalog,
    before: str | None = None,
    base: str = "",
    cursor: tuple[int, int] = (0, 0),
) -> list[lsp.CompletionItem]:
    """What fits where the cursor is (hitabc/editor/complete.py reads `before`, the buffer's
    text up to the cursor); where no context applies: keywords, the names of the program,
    primitives with their parameters as snippets, and the parameters and states of the
    declaration around `line` (1-based) of `path`."""
    if before is not None:
        scope = Scope(result.program if result else None, catalog, path, base, cursor)
        fitting = context_items(before, scope)
        if fitting is not None:
            return fitting
    items: list[lsp.CompletionItem] = [
        lsp.CompletionItem(k, kind=lsp.CompletionItemKind.Keyword) for k in KEYWORDS
    ]
    items.append(
        lsp.CompletionItem(
            "Done", kind=lsp.CompletionItemKind.Constant, detail="built-in state and feature"
        )
    )
    items += _primitive_items(catalog)
    if result is not None:
        items += _program_items(result.program) + _scope_items(result.program, path, line)
    return items


def _program_items(p: Program) -> list[lsp.CompletionItem]:
    items = []
    for table, kind in (
        (p.hfas, lsp.CompletionItemKind.Function),
        (p.aliases, lsp.CompletionItemKind.Function),
        (p.joints, lsp.CompletionItemKind.Function),
        (p.group_features, lsp.CompletionItemKind.Property),
        (p.targets, lsp.CompletionItemKind.Constant),
        (p.agents, lsp.CompletionItemKind.Class),
        (p.controllers, lsp.CompletionItemKind.Class),
    ):
        for name, decl in table.items():
            params_ = [q.text for q in getattr(decl, "params", ())]
            items.append(
                lsp.CompletionItem(
                    name,
                    kind=kind,
                    detail=signature(decl),
                    insert_text=_snippet(name, params_),
                    insert_text_format=(
                        lsp.InsertTextFormat.Snippet if params_ else lsp.InsertTextFormat.PlainText
                    ),
                )
            )
    return items


def _primitive_items(catalog: Catalog) -> list[lsp.CompletionItem]:
    items = []
    for spec in catalog.specs.values():
        kind = (
            lsp.CompletionItemKind.Method
            if spec.kind is PrimitiveKind.ATOMIC
            else lsp.CompletionItemKind.Field
        )
        args = f"({', '.join(spec.params)})" if spec.params else ""
        items.append(
            lsp.CompletionItem(
                spec.name,
                kind=kind,
                detail=f"{spec.kind.value} {spec.name}{args}",
                documentation=spec.doc,
                insert_text=_snippet(spec.name, list(spec.params)),
                insert_text_format=(
                    lsp.InsertTextFormat.Snippet if spec.params else lsp.InsertTextFormat.PlainText
                ),
            )
        )
    return items


def _scope_items(p: Program, path: str, line: int) -> list[lsp.CompletionItem]:
    """The parameters and states of the declaration that holds the line."""
    items = []
    holders: list[ast.BehaviorDecl | ast.AliasDecl | ast.JointDecl | ast.GroupFeatureDecl] = [
        *p.hfas.values(),
        *p.aliases.values(),
        *p.joints.values(),
        *p.group_features.values(),
    ]
    for holder in holders:
        s = holder.span
        if s.file == path and s.line <= line <= s.end_line:
            for q in holder.params:
                items.append(
                    lsp.CompletionItem(
                        q.text, kind=_KIND_OF_KEY["param"], detail=f"parameter of {holder.name}"
                    )
                )
            for st in getattr(holder, "states", ()):
                items.append(
                    lsp.CompletionItem(
                        st.label.text, kind=_KIND_OF_KEY["state"], detail=f"state of {holder.name}"
                    )
                )
    return items


def _snippet(name: str, params: list[str]) -> str:
    if not params:
        return name
    return f"{name}(" + ", ".join(f"${{{i}:{q}}}" for i, q in enumerate(params, 1)) + ")"


def quick_fixes(
    result: CheckResult | None, uri: str, diagnostics: Sequence[lsp.Diagnostic], catalog: Catalog
) -> list[lsp.CodeAction]:
    """A replacement for each did-you-mean; a primitive added to the agent type that lacks
    it (E021, E022)."""
    out: list[lsp.CodeAction] = []
    for diag in diagnostics:
        if diag.source != "hitabc":
            continue
        m = _DID_YOU_MEAN.search(diag.message)
        if m:
            out.append(
                lsp.CodeAction(
                    title=f"Change to '{m.group(1)}'",
                    kind=lsp.CodeActionKind.QuickFix,
                    diagnostics=[diag],
                    is_preferred=True,
                    edit=lsp.WorkspaceEdit(changes={uri: [lsp.TextEdit(diag.range, m.group(1))]}),
                )
            )
        m = _ADD_TO_AGENT.search(diag.message)
        if m and result is not None:
            spec = catalog.get(m.group(1))
            text = m.group(1) + (f"({', '.join(spec.params)})" if spec and spec.params else "")
            edit = _add_primitive(result, text, m.group(2), m.group(3))
            if edit is not None:
                out.append(
                    lsp.CodeAction(
                        title=f"Add '{m.group(1)}' to agent {m.group(3)}",
                        kind=lsp.CodeActionKind.QuickFix,
                        diagnostics=[diag],
                        edit=edit,
                    )
                )
    return out


def _add_primitive(
    result: CheckResult, name: str, kind: str, agent: str
) -> lsp.WorkspaceEdit | None:
    """Append a primitive to the last line of its kind in an agent type (or add the line)."""
    decl = result.program.agents.get(agent)
    if decl is None:
        return None
    uri = from_fs_path(os.path.abspath(decl.span.file)) or decl.span.file
    same = [q for q in decl.primitives if q.kind == kind]
    if same:
        end = same[-1].span
        line, col = end.end_line - 1, end.end_col - 1
        if same[-1].params:  # the span ends at the last parameter: go past the ')'
            row = result.sources.get(end.file, "").split("\n")[line]
            col = row.index(")", col) + 1
        at = lsp.Position(line, col)
        return lsp.WorkspaceEdit(changes={uri: [lsp.TextEdit(lsp.Range(at, at), f", {name}")]})
    close = lsp.Position(decl.span.end_line - 1, decl.span.end_col - 2)
    text = f"    {kind:<7} {name}\n"
    at = lsp.Position(close.line, 0)
    return lsp.WorkspaceEdit(changes={uri: [lsp.TextEdit(lsp.Range(at, at), text)]})
