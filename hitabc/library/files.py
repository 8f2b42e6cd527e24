"""Compiled and trained library files: versioned JSON, checked on load against the shape in
docs/library-format.md (and hitabc/library/schemas/library.schema.json) and for meaning, so that a
library that loads can be run, trained and drawn (docs/reliability.md). Loading never runs
code: plain JSON only, with limits on size, nesting and the hierarchy."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from hitabc.core.catalog import Catalog
from hitabc.core.errors import Diagnostic, LibraryError, Span
from hitabc.core.fileio import write_text
from hitabc.core.inputs import LIBRARY as LIBRARY_CAP
from hitabc.core.inputs import InputError, read_input
from hitabc.core.vocabulary import (
    LIBRARY_FORMAT,
    LIBRARY_KINDS,
    LIBRARY_VERSION,
)
from hitabc.library.references import MAX_REPORTED, ReferenceCheck
from hitabc.library.shape import tree_shape_problems

#: The default cap (HITABC_MAX_LIBRARY_BYTES raises it: hitabc/core/inputs.py).
MAX_LIBRARY_BYTES = LIBRARY_CAP.default
MAX_DEPTH = 200
KINDS = LIBRARY_KINDS
_REQUIRED = {
    "format": str,
    "version": int,
    "kind": str,
    "agent_types": dict,
    "controllers": dict,
    "targets": dict,
    "targets_used": list,
    "behaviors": dict,
    "joints": dict,
    "group_features": dict,
    "entries": dict,
    "instances": list,
}
_JSON_TYPE = {dict: "an object", list: "an array", str: "a string", int: "an integer"}


def dumps(library: dict[str, Any]) -> str:
    """Canonical text: the same library always gives the same bytes."""
    return json.dumps(library, indent=1, sort_keys=True, ensure_ascii=False) + "\n"


def save_library(library: dict[str, Any], path: str | Path) -> None:
    write_text(path, dumps(library))


def _error(path: str, message: str, hint: str = "") -> LibraryError:
    return LibraryError(Diagnostic("E050", message, Span(path, 1, 1), hint=hint))


def _depth(doc: Any) -> int:
    deepest, stack = 0, [(doc, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        if d > MAX_DEPTH:
            return d
        if isinstance(node, dict):
            stack.extend((v, d + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, d + 1) for v in node)
    return deepest


def parse_library(
    text: str, path: str = "<library>", catalog: Catalog | None = None
) -> dict[str, Any]:
    try:
        doc = json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except RecursionError:
        raise _error(path, f"library nests deeper than {MAX_DEPTH} levels") from None
    except (json.JSONDecodeError, ValueError) as e:
        line, col = getattr(e, "lineno", 1), getattr(e, "colno", 1)
        raise LibraryError(
            Diagnostic("E050", f"not valid JSON: {getattr(e, 'msg', e)}", Span(path, line, col))
        ) from None
    check_library(doc, path, catalog)
    return doc


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed in a library")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is not finite; it is not allowed in a library")
    return value


def _is_index(value: Any, n: int) -> bool:
    """An instance id: an int in range (JSON true is not 1 here)."""
    return type(value) is int and 0 <= value < n


def check_library(doc: Any, path: str = "<library>", catalog: Catalog | None = None) -> None:
    """Checks that let the runtime, the trainer and the renderers trust the document: its
    shape, then that every name in it is defined and used as its definition says.

    Primitives of the built-in catalogue are checked for kind and number of targets. Given a
    `catalog` (the one a run has: built-ins plus --primitives modules), a primitive it does
    not hold is refused too; without one, unknown names are left to the run."""
    if not isinstance(doc, dict):
        raise _error(path, "a library is a JSON object")
    if doc.get("format") != LIBRARY_FORMAT:
        raise _error(
            path,
            f"not a hitabc library (format is {doc.get('format')!r})",
            hint="compile a spec with 'hitabc compile SPEC -o LIB.json'",
        )
    version = doc.get("version")
    if type(version) is not int or version != LIBRARY_VERSION:
        raise _error(
            path,
            f"library format version {version!r} is not supported; this "
            f"hitabc reads version {LIBRARY_VERSION}",
            hint="recompile the spec with this hitabc ('hitabc compile SPEC -o "
            "LIB.json'), then train it again",
        )
    if _depth(doc) > MAX_DEPTH:
        raise _error(path, f"library nests deeper than {MAX_DEPTH} levels")
    for key, kind in _REQUIRED.items():
        if not isinstance(doc.get(key), kind):
            raise _error(path, f"field '{key}' is missing or not {_JSON_TYPE[kind]}")
    if doc["kind"] not in KINDS:
        raise _error(path, f"unknown library kind {doc['kind']!r}")
    _check_instances(doc, path)
    problems = ReferenceCheck(doc, catalog).run() or tree_shape_problems(doc)
    if not problems:
        from hitabc.library.scenarios import check_scenarios

        problems = check_scenarios(doc, catalog)
    if problems:
        raise LibraryError(
            [Diagnostic("E050", p, Span(path, 1, 1)) for p in problems[:MAX_REPORTED]]
        )


def _check_instances(doc: dict[str, Any], path: str) -> None:
    n = len(doc["instances"])
    for i, inst in enumerate(doc["instances"]):
        where = f"instances[{i}]"
        if not isinstance(inst, dict) or type(inst.get("id")) is not int or inst["id"] != i:
            raise _error(path, f"{where}: id must equal its position")
        if not isinstance(inst.get("states"), list) or not isinstance(inst.get("features"), list):
            raise _error(path, f"{where}: states and features must be lists")
        for s in inst["states"]:
            if not isinstance(s, dict) or not isinstance(s.get("kind"), str) or "name" not in s:
                raise _error(path, f"{where}: a state needs a name and a kind")
            members = s.get("members", [])
            if not isinstance(members, list):
                raise _error(path, f"{where}: the members of state '{s['name']}' must be a list")
            # A joint member is an instance, "done" or null (continue).
            refs = (
                [s.get("instance")]
                if s["kind"] == "behavior"
                else [m for m in members if m is not None and m != "done"]
            )
            for r in refs:
                if not _is_index(r, n):
                    raise _error(
                        path,
                        f"{where}: state '{s['name']}' refers to instance "
                        f"{r!r}, which does not exist",
                    )
        behavior = inst.get("behavior")
        if behavior is not None and (
            not isinstance(behavior, str) or behavior not in doc["behaviors"]
        ):
            raise _error(path, f"{where}: unknown behavior {behavior!r}")
    for name, iid in doc["entries"].items():
        if not _is_index(iid, n):
            raise _error(path, f"entry '{name}' refers to a missing instance")


def load_library(path: str | Path, catalog: Catalog | None = None) -> dict[str, Any]:
    p = Path(path)
    try:
        data = read_input(str(p), LIBRARY_CAP, stdin=True)
    except InputError as e:
        raise LibraryError(e.diagnostics) from None
    try:
        text = data.decode("utf-8-sig")  # a byte-order mark, as some editors write, is dropped
    except UnicodeDecodeError as e:
        raw = bytes(e.object)  # without the byte-order mark, as e.start counts
        start = raw.rfind(b"\n", 0, e.start) + 1
        line, col = raw.count(b"\n", 0, e.start) + 1, len(raw[start : e.start].decode()) + 1
        raise LibraryError(
            Diagnostic(
                "E050",
                f"library is not UTF-8 text: byte 0x{raw[e.start]:02x} cannot be decoded",
                Span(str(p), line, col),
            )
        ) from None
    return parse_library(text, str(p), catalog)
