"""Compiled and trained library files: versioned JSON, checked on load against the shape in
docs/library-format.md (and hitabc/library/schemas/library.schema.json) and for meaning, so that a
library that loads can be run, trained and drawn (docs/reliability.md). Loading never runs
code: plain JSON only, with limits on size, nesting and the hierarchy."""

from __future__ import annotations

import functools
import json
import math
import os
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
from jsonschema.exceptions import best_match

from hitabc.core.catalog import Catalog
from hitabc.core.errors import Diagnostic, LibraryError, Span
from hitabc.core.fileio import write_text
from hitabc.core.inputs import LIBRARY as LIBRARY_CAP
from hitabc.core.inputs import InputError, read_input
from hitabc.core.vocabulary import LIBRARY_FORMAT, LIBRARY_KINDS, LIBRARY_SCHEMA_VERSION
from hitabc.library.model import LibraryData
from hitabc.library.references import MAX_REPORTED, ReferenceCheck
from hitabc.library.shape import tree_shape_problems

#: The default cap (HITABC_MAX_LIBRARY_BYTES raises it: hitabc/core/inputs.py).
MAX_LIBRARY_BYTES = LIBRARY_CAP.default
MAX_DEPTH = 200
KINDS = LIBRARY_KINDS


@functools.cache
def library_schema() -> dict[str, Any]:
    """The shipped JSON Schema of library files (draft 2020-12)."""
    text = resources.files("hitabc.library").joinpath("schemas/library.schema.json").read_text()
    schema: dict[str, Any] = json.loads(text)
    return schema


@functools.cache
def _validator() -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(library_schema())


def dumps(library: LibraryData | dict[str, Any]) -> str:
    """Canonical text: the same library always gives the same bytes."""
    doc = library.to_json() if isinstance(library, LibraryData) else library
    return json.dumps(doc, indent=1, sort_keys=True, ensure_ascii=False) + "\n"


def save_library(library: LibraryData | dict[str, Any], path: str | os.PathLike[str]) -> None:
    write_text(path, dumps(library))


def library_data(
    doc: Any, path: str = "<library>", catalog: Catalog | None = None, *, schema: bool = True
) -> LibraryData:
    """The typed library of a JSON document, once it passed every check (check_library).
    `schema=False`: a document the compiler made in this process, whose shape the tests
    hold to the schema; only its meaning is checked (the schema's pure-Python validator
    takes seconds on a behavior of thousands of states)."""
    check_library(doc, path, catalog, schema=schema)
    return LibraryData.from_json(doc)


def read_library(path: str | Path, catalog: Catalog | None = None) -> LibraryData:
    """A library file, checked and built into its typed objects."""
    return LibraryData.from_json(load_library(path, catalog))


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


def check_library(
    doc: Any, path: str = "<library>", catalog: Catalog | None = None, *, schema: bool = True
) -> None:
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
    _check_version(doc, path)
    if _depth(doc) > MAX_DEPTH:
        raise _error(path, f"library nests deeper than {MAX_DEPTH} levels")
    if schema:
        _check_schema(doc, path)
    _check_instances(doc, path)
    problems = ReferenceCheck(doc, catalog).run() or tree_shape_problems(doc)
    if not problems:
        from hitabc.library.scenarios import check_scenarios

        problems = check_scenarios(doc, catalog)
    if problems:
        raise LibraryError(
            [Diagnostic("E050", p, Span(path, 1, 1)) for p in problems[:MAX_REPORTED]]
        )


def _check_version(doc: dict[str, Any], path: str) -> None:
    """The schema version the file names against the one this hitabc reads (a file of schema
    version 1 named it `version`)."""
    version = doc.get("schema_version", doc.get("version"))
    if type(version) is int and version == LIBRARY_SCHEMA_VERSION:
        return
    named = "names no schema version" if version is None else f"is schema version {version!r}"
    raise _error(
        path,
        f"library {named}; this hitabc reads schema version {LIBRARY_SCHEMA_VERSION} only",
        hint="recompile the spec with this hitabc ('hitabc compile SPEC -o "
        "LIB.json'), then train it again",
    )


def _json_path(error: jsonschema.ValidationError) -> str:
    """Where in the document: `instances[3].states[0]`, or `the library` at the top."""
    out = ""
    for part in error.absolute_path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "the library"


def _check_schema(doc: dict[str, Any], path: str) -> None:
    """The shape of the document, against the shipped JSON Schema: each error says where and
    what (the most precise error of each failing part)."""
    errors = list(_validator().iter_errors(doc))
    if not errors:
        return
    shown = [best_match([e]) or e for e in errors[:MAX_REPORTED]]
    raise LibraryError(
        [
            Diagnostic("E050", f"{_json_path(e)}: {_schema_message(e)}", Span(path, 1, 1))
            for e in shown
        ]
    )


def _schema_message(error: jsonschema.ValidationError) -> str:
    """The validator's message; for a value that matches none of some alternatives, what each
    alternative says of it (jsonschema alone says only that none matched)."""
    if error.validator not in ("oneOf", "anyOf") or not error.context:
        return str(error.message)
    said = [e.message for e in error.context if not e.relative_path]
    return f"{error.message} ({'; '.join(dict.fromkeys(said))})" if said else str(error.message)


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
