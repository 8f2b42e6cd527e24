"""Completion that reads where the cursor is: the blocks around it (a behavior, its
transitions, a scenario, an agent type), the words before it on its line, an open
parenthesis. The buffer is read as text, so a line being typed (which does not parse yet)
still gets the right answer; names come from the last program of that buffer that parsed.

Contexts, and what each offers:

- top level: the declaration keywords;
- `use "`: the .hitab files next to the buffer (or under the workspace root, for a buffer
  with no file);
- a behavior's body: its line keywords; after `states` the behaviors and atomic primitives
  its owner runs, after `features` the features in scope, after `start` or in `reads` its
  states (the features of its `features` line after the colon);
- a transitions block: its behavior's states at the start of a rule and after `->`, the
  features in scope after `when`;
- `Name(`: the parameters of the primitive, behavior or group feature called (`X:` items),
  then the targets and the parameters of the declaration around it as values;
- a scenario: its line keywords; after `entry` the behaviors; after `marker` the markers the
  targets read; after `place` the groups of the entry's controller and the agent types; in
  `success`/`failure` the groups, markers and test words (`distance(G, M)`,
  `formation(H, T, M, angle)` get groups and markers by position);
- an agent type: `atomic`/`feature`, then the primitives of that kind; a controller:
  `group`, then the agent types and controllers a group can be.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

from lsprotocol import types as lsp

from hitabc.core.catalog import Catalog, PrimitiveKind, PrimitiveSpec
from hitabc.core.vocabulary import DONE, FINISHED, START
from hitabc.editor.index import signature
from hitabc.model.program import Program
from hitabc.syntax import ast
from hitabc.syntax.keywords import TOP_KEYWORDS

K = lsp.CompletionItemKind
BEHAVIOR_KEYWORDS = ("states", "features", "reads", "start", "transitions", "learner")
SCENARIO_KEYWORDS = ("entry", "field", "marker", "obstacle", "place", "success", "failure", "steps")
TEST_WORDS = ("all", "any", "count", "distance", "formation", "and", "or", "not", "true", "false")
CONDITION_WORDS = ("and", "or", "not", "true", "false")
TARGET_WORDS = ("marker", "self", "associated", "closest", "second_closest")
#: Most files offered after `use "`.
MAX_USE_FILES = 200

_TOKEN = re.compile(
    r'(?P<comment>#[^\n]*)|(?P<string>"[^"\n]*"?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)'
    r"|(?P<number>[0-9][0-9.eE+-]*)|(?P<arrow>->)|(?P<newline>\n)|(?P<punct>[^\sA-Za-z0-9_#\"])"
    r"|[ \t\r\f\v]+"
)


@dataclass
class Where:
    """The cursor's surroundings: the open blocks (keyword, name), outermost first, and the
    tokens of its line before it (the word being typed left out)."""

    blocks: list[tuple[str, str]] = field(default_factory=list)
    line: list[str] = field(default_factory=list)
    line_text: str = ""


def locate(text: str) -> Where:
    """Where the end of `text` (everything before the cursor) is."""
    where = Where()
    where.line_text = text[text.rfind("\n") + 1 :]
    typed = re.search(r"[A-Za-z0-9_]+\Z", text)
    if typed:  # the word being typed is not context
        text = text[: typed.start()]
    line: list[str] = []
    for m in _TOKEN.finditer(text):
        kind, value = m.lastgroup, m.group()
        if kind is None or kind == "comment":
            continue
        if kind == "newline":
            line = []
        elif value == "{":
            head = [t for t in line if t not in ("(", ")", ",")]
            keyword = head[0] if head else ""
            name = head[-1] if keyword == "transitions" and "for" in head else ""
            if keyword != "transitions" and len(head) > 1:
                name = head[2] if head[:2] == ["group", "feature"] and len(head) > 2 else head[1]
            where.blocks.append((keyword, name))
            line = []
        elif value == "}":
            if where.blocks:
                where.blocks.pop()
            line = []
        else:
            line.append(value)
    where.line = line
    return where


def open_call(tokens: list[str]) -> tuple[str, int] | None:
    """(callee, index of the argument) of the innermost parenthesis left open, if a name
    comes before it."""
    depth_commas: list[tuple[int, int]] = []  # (position of '(', commas seen)
    for i, t in enumerate(tokens):
        if t == "(":
            depth_commas.append((i, 0))
        elif t == ")" and depth_commas:
            depth_commas.pop()
        elif t == "," and depth_commas:
            pos, commas = depth_commas[-1]
            depth_commas[-1] = (pos, commas + 1)
    if not depth_commas:
        return None
    pos, commas = depth_commas[-1]
    if pos == 0 or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", tokens[pos - 1]):
        return None
    return tokens[pos - 1], commas


def _item(
    label: str, kind: lsp.CompletionItemKind, detail: str = "", **kw: object
) -> lsp.CompletionItem:
    return lsp.CompletionItem(label, kind=kind, detail=detail or None, **kw)  # type: ignore[arg-type]


def _words(words: tuple[str, ...] | list[str]) -> list[lsp.CompletionItem]:
    return [_item(w, K.Keyword) for w in words]


@dataclass
class Scope:
    """What the names come from: the last program of the buffer that parsed, the catalogue,
    the buffer's file (empty for a buffer with no file) and the folder `use` starts from."""

    program: Program | None
    catalog: Catalog
    path: str
    base: str
    #: the cursor (0-based line and character), for edits that replace what was typed
    cursor: tuple[int, int] = (0, 0)


def context_items(text: str, scope: Scope) -> list[lsp.CompletionItem] | None:
    """The completions for the end of `text`, or None where no context applies (the caller
    then offers everything)."""
    use = re.search(r'^\s*use\s+"([^"]*)\Z', text[text.rfind("\n") + 1 :])
    if use:
        return _use_files(scope, use.group(1))
    where = locate(text)
    outside = re.sub(r'"[^"]*"', "", where.line_text)
    if '"' in outside or "#" in outside:
        return []  # inside a string or a comment
    call = open_call(where.line)
    kind = where.blocks[-1][0] if where.blocks else ""
    if call is not None:
        return _call_items(where, scope, *call)
    if kind == "transitions":
        return _rule_items(where, scope)
    if kind == "behavior":
        return _behavior_items(where, scope)
    if kind == "scenario":
        return _scenario_items(where, scope)
    if kind == "agent":
        return _agent_items(where, scope)
    if kind == "controller":
        return _controller_items(where, scope)
    if not where.blocks:
        return _top_items(where, scope)
    return None


# ---- what a behavior has --------------------------------------------------------------------


def _behavior_of(where: Where) -> str:
    """The behavior whose states a transitions block (or a behavior body) is about."""
    for keyword, name in reversed(where.blocks):
        if keyword == "behavior" or (keyword == "transitions" and name):
            return name
    return ""


def _states(scope: Scope, behavior: str) -> list[lsp.CompletionItem]:
    decl = scope.program.hfas.get(behavior) if scope.program else None
    labels = [s.label.text for s in decl.states] if decl else []
    return [_item(s, K.EnumMember, f"state of {behavior}") for s in dict.fromkeys(labels)]


def _features(scope: Scope, behavior: str) -> list[lsp.CompletionItem]:
    """The features a behavior can read: its owner's feature primitives (an agent type) or
    the group features on its controller, and the built-in Done and Finished."""
    p = scope.program
    items = [
        _item(DONE, K.Constant, "built-in feature: the current state's behavior is done"),
        _item(FINISHED, K.Constant, "built-in feature: this behavior has reached Done"),
    ]
    decl = p.hfas.get(behavior) if p else None
    if p is None or decl is None:
        return items + [_prim(s.name, s.params, scope) for s in _catalog(scope, "feature")]
    owner = decl.owner.text
    if owner in p.agents:
        for q in p.agent_primitives(owner, PrimitiveKind.FEATURE).values():
            items.append(_prim(q.name.text, [x.text for x in q.params], scope))
    for name, gf in p.group_features.items():
        if gf.controller.text == owner:
            items.append(_decl_item(name, gf, K.Property))
    return items


def _runnable(scope: Scope, behavior: str) -> list[lsp.CompletionItem]:
    """What a state of the behavior can run: behaviors, and its agent's atomic primitives."""
    p = scope.program
    if p is None:
        return [_prim(s.name, s.params, scope) for s in _catalog(scope, "atomic")]
    items = [
        _decl_item(n, d, K.Function)
        for table in (p.hfas, p.aliases, p.joints)
        for n, d in table.items()
        if n != behavior
    ]
    decl = p.hfas.get(behavior)
    if decl is not None and decl.owner.text in p.agents:
        for q in p.agent_primitives(decl.owner.text, PrimitiveKind.ATOMIC).values():
            items.append(_prim(q.name.text, [x.text for x in q.params], scope))
    return items


def _rule_items(where: Where, scope: Scope) -> list[lsp.CompletionItem]:
    behavior = _behavior_of(where)
    line = where.line
    if "when" in line:
        return _features(scope, behavior) + _words(CONDITION_WORDS)
    if line[-1:] == ["->"]:
        states = _states(scope, behavior)
        if DONE not in {i.label for i in states}:
            states.append(_item(DONE, K.EnumMember, "built-in state: the behavior is done"))
        return states
    if not line:
        return [_item(START, K.EnumMember, "built-in start state")] + _states(scope, behavior)
    if len(line) == 3 and line[1] == "->":
        return _words(["when"])
    return []


def _behavior_items(where: Where, scope: Scope) -> list[lsp.CompletionItem]:
    behavior, line = _behavior_of(where), where.line
    if not line:
        return _words(BEHAVIOR_KEYWORDS)
    first = line[0]
    if first == "states":
        return _runnable(scope, behavior) if line[-1] in ("states", ",", "=") else []
    if first == "features":
        return _features(scope, behavior) if line[-1] in ("features", ",") else []
    if first == "start":
        return _states(scope, behavior) if len(line) == 1 else []
    if first == "reads":
        if ":" not in line:
            return _states(scope, behavior) + [_item(START, K.EnumMember, "built-in start state")]
        return _features(scope, behavior)
    return []


# ---- calls ------------------------------------------------------------------------------


def _params_of(scope: Scope, callee: str) -> list[str] | None:
    spec = scope.catalog.get(callee)
    p = scope.program
    if p is not None:
        for table in (p.hfas, p.aliases, p.joints, p.group_features):
            decl = table.get(callee)
            if decl is not None:
                return [q.text for q in decl.params]
        for agent in p.agents.values():
            for q in agent.primitives:
                if q.name.text == callee:
                    return [x.text for x in q.params]
    return list(spec.all_params) if spec is not None else None


def _call_items(where: Where, scope: Scope, callee: str, index: int) -> list[lsp.CompletionItem]:
    if where.blocks and where.blocks[-1][0] == "scenario" and callee in ("distance", "formation"):
        groups, markers = _groups(where, scope), _markers(scope)
        if callee == "distance":
            return groups if index == 0 else markers if index == 1 else []
        return groups if index < 2 else markers if index == 2 else []
    params = _params_of(scope, callee)
    if params is None:
        return []
    items = [
        _item(
            f"{q}:",
            K.Field,
            f"parameter {i} of {callee}({', '.join(params)})",
            insert_text=f"{q}: ",
            sort_text=f"0{i:02d}",
        )
        for i, q in enumerate(params, 1)
    ]
    if scope.program is not None:
        for name, t in scope.program.targets.items():
            items.append(_item(name, K.Constant, f"target {name} = {t.expr}", sort_text=f"1{name}"))
    for q in _enclosing_params(where, scope):
        items.append(_item(q, K.Variable, "parameter", sort_text=f"1{q}"))
    return items


def _enclosing_params(where: Where, scope: Scope) -> list[str]:
    p = scope.program
    behavior = _behavior_of(where)
    if p is None or not behavior:
        return []
    decl = p.hfas.get(behavior)
    return [q.text for q in decl.params] if decl else []


# ---- scenarios ----------------------------------------------------------------------------


def _scenario_decl(where: Where, scope: Scope) -> ast.ScenarioDecl | None:
    name = where.blocks[-1][1]
    return scope.program.scenarios.get(name) if scope.program else None


def _groups(where: Where, scope: Scope) -> list[lsp.CompletionItem]:
    """The groups of the scenario's entry: the groups of the controller it runs on."""
    p, sc = scope.program, _scenario_decl(where, scope)
    if p is None:
        return []
    entry = sc.entry.text if sc is not None and sc.entry is not None else ""
    owner = p.behavior_owner(entry) if entry else None
    controllers = [p.controllers[owner]] if owner in p.controllers else list(p.controllers.values())
    return [
        _item(g.name.text, K.Class, f"group {g.index} {g.name.text}: {g.type.text} of {c.name}")
        for c in controllers
        for g in c.groups
    ]


def _markers(scope: Scope) -> list[lsp.CompletionItem]:
    """The markers the targets read (`target Goal = marker "HomeBase"`), by either name."""
    items = []
    for name, t in (scope.program.targets if scope.program else {}).items():
        if t.expr.kind == "marker":
            items.append(_item(t.expr.marker, K.Constant, f"marker read by target {name}"))
            items.append(_item(name, K.Constant, f"target {name} = {t.expr}"))
    return list({i.label: i for i in items}.values())


def _scenario_items(where: Where, scope: Scope) -> list[lsp.CompletionItem]:
    line, p = where.line, scope.program
    if not line:
        return _words(SCENARIO_KEYWORDS)
    first = line[0]
    if first == "entry" and len(line) == 1:
        if p is None:
            return []
        return [
            _decl_item(n, d, K.Function)
            for table in (p.aliases, p.hfas, p.joints)
            for n, d in table.items()
        ]
    if first == "marker" and len(line) == 1:
        return [i for i in _markers(scope) if i.detail and i.detail.startswith("marker")]
    if first == "place" and len(line) == 1:
        agents = [_item(a, K.Class, "agent type") for a in (p.agents if p else {})]
        return _groups(where, scope) + agents
    if first in ("success", "failure"):
        return _groups(where, scope) + _markers(scope) + _words(TEST_WORDS)
    return []


# ---- agent types, controllers, the top level --------------------------------------------


def _catalog(scope: Scope, kind: str) -> list[PrimitiveSpec]:
    return [s for s in scope.catalog.specs.values() if s.kind.value == kind]


def _agent_items(where: Where, scope: Scope) -> list[lsp.CompletionItem]:
    line = where.line
    if not line:
        return _words(("atomic", "feature"))
    if line[0] in ("atomic", "feature") and line[-1] in (line[0], ","):
        return [_prim(s.name, s.params, scope) for s in _catalog(scope, line[0])]
    return []


def _controller_items(where: Where, scope: Scope) -> list[lsp.CompletionItem]:
    line, p = where.line, scope.program
    if not line:
        return _words(("group",))
    if line[0] == "group" and line[-1] == ":" and p is not None:
        return [_item(a, K.Class, "agent type") for a in p.agents] + [
            _item(c, K.Class, "controller") for c in p.controllers
        ]
    return []


def _top_items(where: Where, scope: Scope) -> list[lsp.CompletionItem] | None:
    line, p = where.line, scope.program
    if not line:
        return _words(TOP_KEYWORDS)
    if line == ["group"]:
        return _words(("feature",))
    if line == ["transitions"]:
        return _words(("for",))
    if line[-1] in ("for", "on") and p is not None:
        owners = [] if line[-1] == "on" else [_item(a, K.Class, "agent type") for a in p.agents]
        return owners + [_item(c, K.Class, "controller") for c in p.controllers]
    if line[:2] == ["transitions", "for"] and len(line) == 2 and p is not None:
        return [_decl_item(n, d, K.Function) for n, d in p.hfas.items()]
    if line[0] == "target" and line[-1] == "=":
        return _words(TARGET_WORDS)
    return None


def _use_files(scope: Scope, typed: str) -> list[lsp.CompletionItem]:
    """The .hitab files under the folder `use` starts from, as `use` would name them."""
    base = scope.base
    out: list[lsp.CompletionItem] = []
    if not base or not os.path.isdir(base):
        return out
    here = os.path.abspath(scope.path) if scope.path else ""
    line, char = scope.cursor
    typed_range = lsp.Range(lsp.Position(line, char - len(typed)), lsp.Position(line, char))
    for folder, dirs, files in os.walk(base):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d != "node_modules")
        for f in sorted(files):
            full = os.path.join(folder, f)
            if not f.endswith(".hitab") or os.path.abspath(full) == here:
                continue
            rel = os.path.relpath(full, base).replace(os.sep, "/")
            out.append(_item(rel, K.File, "spec file", text_edit=lsp.TextEdit(typed_range, rel)))
            if len(out) >= MAX_USE_FILES:
                return out
    return out


# ---- items --------------------------------------------------------------------------------


def _snippet(name: str, params: list[str] | tuple[str, ...]) -> str:
    if not params:
        return name
    return f"{name}(" + ", ".join(f"${{{i}:{q}}}" for i, q in enumerate(params, 1)) + ")"


def _prim(name: str, params: list[str] | tuple[str, ...], scope: Scope) -> lsp.CompletionItem:
    spec = scope.catalog.get(name)
    kind = spec.kind.value if spec is not None else "primitive"
    args = f"({', '.join(params)})" if params else ""
    return _item(
        name,
        K.Method if kind == "atomic" else K.Field,
        f"{kind} {name}{args}",
        documentation=spec.doc if spec is not None else None,
        insert_text=_snippet(name, params),
        insert_text_format=lsp.InsertTextFormat.Snippet if params else None,
    )


def _decl_item(name: str, decl: object, kind: lsp.CompletionItemKind) -> lsp.CompletionItem:
    params = [q.text for q in getattr(decl, "params", ())]
    return _item(
        name,
        kind,
        signature(decl),
        insert_text=_snippet(name, params),
        insert_text_format=lsp.InsertTextFormat.Snippet if params else None,
    )
