"""Fuzzing every kind of file hitabc reads: demonstration CSVs, library JSON (its text and its
parsed structure) and, in the long run, .hitab specs. Whatever the input, the outcome is a
success or our diagnostics (a HitabError whose codes are in hitabc.core.codes and whose positions
lie in the file), never another exception. A library that loads is also run for 3 ticks,
explained and checked against a demonstration; demonstrations that load are trained on and
the trained library is checked and run; a fuzzed spec that validates is compiled and run.

The quick tests (QUICK examples each) run in the normal suite. The `slow` tests run
HITABC_FUZZ_EXAMPLES examples per input kind (default 1000; `make fuzz` sets 10,000)."""

from __future__ import annotations

import copy
import csv
import io
import json
import os
import re
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from conftest import CORPUS, GOOD, ROOT, SPECS, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hitabc.compiler import compile_program
from hitabc.compiler.pipeline import library_from
from hitabc.core.catalog import Catalog
from hitabc.core.codes import CODES
from hitabc.core.diagnostics import render_json, render_text
from hitabc.core.errors import Diagnostic, HitabError, LibraryError, RunError
from hitabc.learning.explain import explain
from hitabc.learning.learners import LearnOptions
from hitabc.learning.samples import load_demos, read_demo_file
from hitabc.learning.train import forget_training, train_from_demos, train_library
from hitabc.library import check_library, dumps, load_library
from hitabc.model.check import check
from hitabc.render import render_behavior, render_hierarchy, render_tree
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.simulate import simulate
from hitabc.syntax import grammar_text

QUICK = 50
EXAMPLES = int(os.environ.get("HITABC_FUZZ_EXAMPLES", "1000"))
_HEALTH = [
    HealthCheck.too_slow,
    HealthCheck.data_too_large,
    HealthCheck.large_base_example,
    HealthCheck.filter_too_much,
]
QUICK_RUN = settings(max_examples=QUICK, deadline=None, suppress_health_check=_HEALTH)
LONG_RUN = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=_HEALTH)

COLUMN = ROOT / "specs" / "formations" / "column.hitab"
TRAINER_COLUMN = ROOT / "specs" / "formations" / "trainer" / "column.hitab"
TEAMS = CORPUS / "good" / "teams.hitab"
GOOD_DEMOS = sorted((CORPUS / "demos" / "good").glob("*.csv"))
BAD_DEMOS = sorted((CORPUS / "demos" / "bad").glob("*.csv"))
#: What a run may check against: the primitives that are built in.
BUILTIN = Catalog.builtin()
#: Errors raised by the runtime while setting up a run carry no code of their own yet.
#: Inputs tried per kind in this process (the long runs report and check theirs).
TRIED = {"spec": 0, "demo": 0, "library": 0}
#: ... and of those, how many got all the way through (loaded, trained or compiled, and ran).
PASSED = {"spec": 0, "demo": 0, "library": 0}


# ---- seeds ---------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder for fuzzed files, with a copy of specs/ and of the good corpus laid out as in
    the repository: a mutated spec is written beside its seed, so its includes resolve."""
    root = tmp_path_factory.mktemp("fuzz")
    for tree in (ROOT / "specs", CORPUS / "good"):
        shutil.copytree(tree, root / tree.relative_to(ROOT))
    return root


@pytest.fixture(scope="session")
def column() -> dict[str, Any]:
    return library_from(str(COLUMN))


@pytest.fixture(scope="session")
def demo_seeds(tmp_path_factory: pytest.TempPathFactory) -> list[bytes]:
    """A demonstration recorded by the scripted trainer, the good corpus and the bad one."""
    out = tmp_path_factory.mktemp("demos") / "AlignFront.csv"
    result = run_cli(
        "demonstrate",
        str(TRAINER_COLUMN),
        "-b",
        "AlignFront",
        "-e",
        "Column",
        "--episodes",
        "1",
        "--rounds",
        "1",
        "--steps",
        "200",
        "-o",
        str(out),
    )
    assert result.exit_code == 0, result.output
    return [out.read_bytes(), *(p.read_bytes() for p in GOOD_DEMOS + BAD_DEMOS)]


@pytest.fixture(scope="session")
def library_seeds(
    column: dict[str, Any], demo_seeds: list[bytes], tmp_path_factory: pytest.TempPathFactory
) -> list[str]:
    """Library texts: compiled (learned and authored transitions, a controller of
    controllers) and trained (tree and kNN slots)."""
    folder = tmp_path_factory.mktemp("seed_demos")
    for i, data in enumerate(demo_seeds[: 1 + len(GOOD_DEMOS)]):
        (folder / f"{i}.csv").write_bytes(data)
        try:  # the good corpus may lag behind a spec that is being edited
            load_demos([folder / f"{i}.csv"], column)
        except HitabError:
            (folder / f"{i}.csv").unlink()
    libs = [column, library_from(str(TRAINER_COLUMN)), library_from(str(TEAMS))]
    libs += [train_library(column, [folder], learner) for learner in ("tree", "knn")]
    return [dumps(lib) for lib in libs]


# ---- what every outcome must be --------------------------------------------------------------
def _line_count(data: bytes | str) -> int:
    text = data.decode("utf-8", "replace") if isinstance(data, bytes) else data
    return text.count("\n") + text.count("\r") + 1


def assert_ours(
    diags: list[Diagnostic], path: Path | None = None, data: bytes | str | None = None
) -> None:
    """Our diagnostics: known codes, a message, and a position inside the file they name."""
    assert diags, "an error without diagnostics"
    for d in diags:
        assert d.code in CODES, d.headline()
        assert d.message.strip(), d.headline()
        if path is not None:
            assert d.span.file == str(path), d.headline()
            assert d.span.line >= 0 and d.span.col >= 0, d.headline()
            if data is not None:
                assert d.span.line <= _line_count(data), d.headline()
    render_text(diags, {})
    render_json(diags)


def exercise_library(lib: dict[str, Any], choice: int, demo: Path | None = None) -> None:
    """What users do with a library that loaded: run an entry for 3 ticks, explain, draw and
    retrain it, check a demonstration against it. Only our errors may come out."""
    try:
        program = RuntimeProgram(lib)
        entries = sorted(lib["entries"])
        if entries:
            simulate(program, entries[choice % len(entries)], {}, 3)
    except (LibraryError, RunError) as e:
        assert_ours(e.diagnostics)
    behaviors = sorted(lib["behaviors"])
    name = behaviors[choice % len(behaviors)] if behaviors else "Nothing"
    for show in (explain, render_behavior, render_tree, render_hierarchy):
        try:
            show(lib, name if show in (explain, render_behavior) else None)
        except HitabError as e:
            assert_ours(e.diagnostics)
    forget_training(copy.deepcopy(lib))
    if demo is not None:
        _, diags = read_demo_file(demo, lib)
        if diags:
            assert_ours(diags, demo)


def library_outcome(workdir: Path, data: bytes, choice: int = 0) -> None:
    TRIED["library"] += 1
    path = workdir / "fuzzed.json"
    path.write_bytes(data)
    try:
        lib = load_library(path, BUILTIN)
    except LibraryError as e:
        assert_ours(e.diagnostics, path, data)
        return
    exercise_library(lib, choice, GOOD_DEMOS[choice % len(GOOD_DEMOS)])
    PASSED["library"] += 1


def demo_outcome(workdir: Path, library: dict[str, Any], data: bytes, choice: int = 0) -> None:
    TRIED["demo"] += 1
    path = workdir / "fuzzed.csv"
    path.write_bytes(data)
    try:
        demos = load_demos([path], library)
    except HitabError as e:
        assert_ours(e.diagnostics, path, data)
        return
    learner = ("tree", "knn")[choice % 2]
    try:
        trained = train_from_demos(library, demos, learner, LearnOptions(k=1 + choice % 3))
    except HitabError as e:
        assert_ours(e.diagnostics, path, data)
        return
    check_library(json.loads(dumps(trained)), "trained", BUILTIN)
    exercise_library(trained, choice)
    PASSED["demo"] += 1


def spec_outcome(workdir: Path, folder: str, data: bytes, choice: int = 0) -> None:
    """As the front-end fuzzers (tests/test_frontend_fuzz.py), and further: a spec that
    validates compiles to a library that check_library accepts and that runs."""
    TRIED["spec"] += 1
    path = workdir / folder / "fuzzed.hitab"
    path.write_bytes(data)
    result = check([str(path)])
    if result.diagnostics:
        assert_ours(result.diagnostics)
        render_text(result.diagnostics, result.sources)
    if not result.ok:
        return
    try:
        lib = compile_program(result.program)
    except HitabError as e:
        assert_ours(e.diagnostics)
        return
    check_library(json.loads(dumps(lib)), str(path), BUILTIN)
    exercise_library(lib, choice)
    PASSED["spec"] += 1


# ---- generic text mutations ------------------------------------------------------------------
Seeds = list[bytes]


@st.composite
def truncated(draw: st.DrawFn, seeds: Seeds) -> bytes:
    data = draw(st.sampled_from(seeds))
    return data[: draw(st.integers(0, len(data)))]


@st.composite
def char_edits(draw: st.DrawFn, seeds: Seeds, alphabet: str) -> bytes:
    """A few characters deleted, inserted, replaced or swapped (as text, re-encoded)."""
    text = draw(st.sampled_from(seeds)).decode("utf-8", "surrogateescape")
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, max(len(text) - 1, 0)))
        ch = draw(st.sampled_from(alphabet) | st.characters(codec="utf-8"))
        kind = draw(st.sampled_from(["delete", "insert", "replace", "swap"]))
        if kind == "delete":
            text = text[:i] + text[i + 1 :]
        elif kind == "insert":
            text = text[:i] + ch + text[i:]
        elif kind == "replace":
            text = text[:i] + ch + text[i + 1 :]
        else:
            text = text[:i] + text[i + 1 : i + 2] + text[i : i + 1] + text[i + 2 :]
    return text.encode("utf-8", "surrogateescape")


@st.composite
def line_edits(draw: st.DrawFn, seeds: Seeds) -> bytes:
    """Lines swapped, deleted, or a block of them duplicated somewhere else."""
    lines = draw(st.sampled_from(seeds)).split(b"\n")
    kind = draw(st.sampled_from(["swap", "delete", "duplicate"]))
    i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
    if kind == "swap":
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == "delete":
        del lines[min(i, j) : max(i, j) + 1]
    else:
        at = draw(st.integers(0, len(lines)))
        lines[at:at] = lines[min(i, j) : max(i, j) + 1]
    return b"\n".join(lines)


@st.composite
def token_soup(draw: st.DrawFn, tokens: list[str], seps: list[str]) -> bytes:
    words = draw(st.lists(st.sampled_from(tokens), max_size=80))
    out: list[str] = []
    for w in words:
        out += [w, draw(st.sampled_from(seps))]
    return "".join(out).encode("utf-8")


@st.composite
def re_encoded(draw: st.DrawFn, seeds: Seeds) -> bytes:
    """The same text with a byte-order mark, CRLF or CR line ends, tabs, or in another
    encoding than UTF-8."""
    text = draw(st.sampled_from(seeds)).decode("utf-8", "replace")
    kind = draw(st.sampled_from(["bom", "crlf", "cr", "tabs", "utf-16", "latin-1", "nul"]))
    if kind == "bom":
        return b"\xef\xbb\xbf" + text.encode("utf-8")
    if kind == "crlf":
        return text.replace("\n", "\r\n").encode("utf-8")
    if kind == "cr":
        return text.replace("\n", "\r").encode("utf-8")
    if kind == "tabs":
        return text.replace(" ", "\t").replace(",", "\t,").encode("utf-8")
    if kind == "utf-16":
        return text.encode("utf-16")
    if kind == "nul":
        i = draw(st.integers(0, len(text)))
        return (text[:i] + "\x00" + text[i:]).encode("utf-8")
    return (text + "\ncaf\u00e9,\u00ff\n").encode("latin-1", "replace")


# ---- demonstration CSVs ----------------------------------------------------------------------
CSV_CHARS = ',"\n\r \t.-+eE0123456789\x00\ufeffaZ_()'
CELL_TOKENS = [
    "AlignFront",
    "GotoAvoid",
    "FormCol",
    "AlignTailCol",
    "Column",
    "GotoHead",
    "Start",
    "Done",
    "TurnToward",
    "MoveToward",
    "InitHT",
    "switch",
    "continuation",
    "Switch",
    "behavior",
    "episode",
    "step",
    "agent",
    "state",
    "next_state",
    "kind",
    "AngleTo(X)",
    "DistanceTo(X)",
    "Done",
    "MidsDone",
    '"TailAligned(Me, A, T)"',
    "0",
    "1",
    "-1",
    "7",
    "0.5",
    "1e308",
    "1e999",
    "-1e999",
    "nan",
    "NaN",
    "inf",
    "-Infinity",
    "0x10",
    "1_000",
    "",
    " ",
    '"',
    '""',
    '"a,b"',
    "\u00e9",
    "1" * 400,
]


@st.composite
def cell_edits(draw: st.DrawFn, seeds: Seeds) -> bytes:
    """Cells of a real file replaced by names, numbers and oddities, or rows cut short or
    grown; the file stays valid CSV, so the row checks get fuzzed."""
    text = draw(st.sampled_from(seeds)).decode("utf-8", "replace")
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if not rows:
        return text.encode("utf-8")
    for _ in range(draw(st.integers(1, 5))):
        r = draw(st.integers(0, len(rows) - 1))
        row = rows[r]
        kind = draw(st.sampled_from(["replace", "replace", "drop", "add", "copy_row"]))
        if kind == "copy_row":
            rows.insert(draw(st.integers(0, len(rows))), list(row))
        elif kind == "add":
            row.insert(draw(st.integers(0, len(row))), draw(st.sampled_from(CELL_TOKENS)))
        elif row:
            c = draw(st.integers(0, len(row) - 1))
            if kind == "drop":
                del row[c]
            else:
                row[c] = draw(st.sampled_from(CELL_TOKENS) | st.text(max_size=8))
    out = io.StringIO()
    csv.writer(out, lineterminator=draw(st.sampled_from(["\n", "\r\n"]))).writerows(rows)
    return out.getvalue().encode("utf-8", "surrogatepass")


VALUES = st.one_of(
    st.sampled_from(["0", "1", "0.0", "-0", "1e-300", "1e300", "180", "-180"]),
    st.floats(-1e6, 1e6).map(repr),
    st.integers(-10, 10).map(str),
)


@st.composite
def plausible_demos(draw: st.DrawFn, seeds: Seeds) -> bytes:
    """A good file with other feature values and next states, rows dropped, repeated and
    shuffled: it still loads (mostly), so training and the trained run get fuzzed."""
    rows = list(
        csv.reader(io.StringIO(draw(st.sampled_from(seeds)).decode("utf-8-sig"), newline=""))
    )
    header, body = rows[0], [r for r in rows[1:] if len(r) == len(rows[0])]
    col = {name: i for i, name in enumerate(header)}
    states = sorted({r[col["next_state"]] for r in body} | {r[col["state"]] for r in body})
    features = [i for i, name in enumerate(header) if name not in col or i >= 7]
    out = [header]
    for row in draw(st.lists(st.sampled_from(body), min_size=1, max_size=40)):
        row = list(row)
        for i in features:
            row[i] = draw(VALUES) if row[i] not in ("0", "1") else draw(st.sampled_from("01"))
        if row[col["kind"]] == "switch":
            row[col["next_state"]] = draw(st.sampled_from(states))
        out.append(row)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(out)
    return buf.getvalue().encode("utf-8")


def demo_inputs(seeds: Seeds) -> st.SearchStrategy[bytes]:
    good = seeds[: 1 + len(GOOD_DEMOS)]
    return st.one_of(
        truncated(seeds),
        char_edits(seeds, CSV_CHARS),
        line_edits(seeds),
        cell_edits(seeds),
        re_encoded(seeds),
        st.binary(max_size=400),
        token_soup(CELL_TOKENS, [",", ",", "\n", "\r\n", '"', " "]),
        plausible_demos(good),
        plausible_demos(good),
        cell_edits(good),
    )


DEMO_FAMILIES: dict[str, Callable[[Seeds], st.SearchStrategy[bytes]]] = {
    "text": lambda s: st.one_of(truncated(s), char_edits(s, CSV_CHARS), line_edits(s)),
    "cells": cell_edits,
    "plausible": lambda s: plausible_demos(s[: 1 + len(GOOD_DEMOS)]),
    "bytes": lambda s: st.one_of(
        re_encoded(s), st.binary(max_size=400), token_soup(CELL_TOKENS, [",", "\n", '"'])
    ),
}


@pytest.mark.parametrize("family", sorted(DEMO_FAMILIES))
def test_fuzzed_demonstrations_load_or_are_reported(
    family: str, workdir: Path, column: dict[str, Any], demo_seeds: Seeds
) -> None:
    @QUICK_RUN
    @given(data=DEMO_FAMILIES[family](demo_seeds), choice=st.integers(0, 30))
    def fuzz(data: bytes, choice: int) -> None:
        demo_outcome(workdir, column, data, choice)

    fuzz()


# ---- library JSON: text --------------------------------------------------------------------
JSON_CHARS = '{}[],:"\\ \n-+.eE0123456789tfnul'
JSON_TOKENS = [
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    '"format"',
    '"hitabc-library"',
    '"version"',
    "1",
    '"kind"',
    '"compiled"',
    '"trained"',
    '"instances"',
    '"states"',
    '"behaviors"',
    '"entries"',
    '"name"',
    '"Start"',
    "true",
    "false",
    "null",
    "0",
    "-1",
    "1e999",
    "NaN",
    "Infinity",
    '"\\ud800"',
    '"\\u0000"',
    "99999999999999999999",
]


def library_text_inputs(seeds: Seeds) -> st.SearchStrategy[bytes]:
    return st.one_of(
        truncated(seeds),
        char_edits(seeds, JSON_CHARS),
        line_edits(seeds),
        re_encoded(seeds),
        st.binary(max_size=400),
        token_soup(JSON_TOKENS, ["", " ", "\n"]),
    )


# ---- library JSON: structure ---------------------------------------------------------------
Path_ = tuple[Any, ...]


def json_paths(doc: Any) -> list[Path_]:
    """The path of every value inside doc (not doc itself), without recursion."""
    out: list[Path_] = []
    stack: list[tuple[Any, Path_]] = [(doc, ())]
    while stack:
        node, prefix = stack.pop()
        items = (
            node.items()
            if isinstance(node, dict)
            else (enumerate(node) if isinstance(node, list) else ())
        )
        for k, v in items:
            out.append((*prefix, k))
            stack.append((v, (*prefix, k)))
    return out


def _at(doc: Any, path: Path_) -> tuple[Any, Any]:
    node = doc
    for k in path[:-1]:
        node = node[k]
    return node, path[-1]


HUGE = [10**18, 2**63, -(2**63), 10**400, -1, 0, 1e308, -1e308, 5e-324, 2**31]
json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-3, 20)
    | st.sampled_from(HUGE)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=6)
    | st.sampled_from(
        [
            "done",
            "Start",
            "Done",
            "FormCol",
            "atomic",
            "behavior",
            "joint",
            "group",
            "primitive",
            "trained",
            "tree",
            "knn",
            "closest",
        ]
    ),
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(
            st.sampled_from(
                [
                    "kind",
                    "name",
                    "instance",
                    "members",
                    "id",
                    "source",
                    "op",
                    "args",
                    "feature",
                    "const",
                    "x",
                ]
            ),
            inner,
            max_size=3,
        )
    ),
    max_leaves=6,
)


def _leaves(doc: Any, paths: list[Path_], kind: type) -> list[Any]:
    values = []
    for p in paths:
        node, key = _at(doc, p)
        if type(node[key]) is kind:
            values.append(node[key])
    return values


@st.composite
def structure_mutations(draw: st.DrawFn, seeds: list[str]) -> bytes:
    """A parsed library with one to four edits: a key or item deleted, a value of another
    type, a huge number, a value nested hundreds deep, a value copied from elsewhere in the
    same library, a name or a number replaced by another of the same library, a number
    moved by one. The last ones keep the shape and break the meaning."""
    doc = json.loads(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(1, 4))):
        paths = json_paths(doc)
        if not paths:
            break
        node, key = _at(doc, paths[draw(st.integers(0, len(paths) - 1))])
        kind = draw(
            st.sampled_from(
                ["delete", "retype", "huge", "nest", "copy", "same", "same", "same", "shift"]
            )
        )
        value = node[key]
        if kind == "same" and type(value) in (str, int):
            others = _leaves(doc, paths, type(value)) + (
                [-1, 0, 1] if type(value) is int else ["done", ""]
            )
            node[key] = draw(st.sampled_from(others))
        elif kind == "delete":
            del node[key]
        elif kind == "retype":
            node[key] = draw(json_values)
        elif kind == "huge":
            node[key] = draw(st.sampled_from(HUGE))
        elif kind == "nest":
            for _ in range(draw(st.sampled_from([1, 2, 50, 199, 201, 400]))):
                node[key] = [node[key]] if draw(st.booleans()) else {"x": node[key]}
        elif kind == "copy":
            other, okey = _at(doc, paths[draw(st.integers(0, len(paths) - 1))])
            node[key] = copy.deepcopy(other[okey])
        elif type(value) is int:
            node[key] = value + draw(st.sampled_from([-1, 1, -100, 100]))
    return json.dumps(doc).encode("utf-8")


def test_fuzzed_library_text_loads_or_is_refused(workdir: Path, library_seeds: list[str]) -> None:
    @QUICK_RUN
    @given(
        data=library_text_inputs([s.encode("utf-8") for s in library_seeds]),
        choice=st.integers(0, 30),
    )
    def fuzz(data: bytes, choice: int) -> None:
        library_outcome(workdir, data, choice)

    fuzz()


def test_fuzzed_library_structure_loads_or_is_refused(
    workdir: Path, library_seeds: list[str]
) -> None:
    @settings(QUICK_RUN, max_examples=3 * QUICK)
    @given(data=structure_mutations(library_seeds), choice=st.integers(0, 30))
    def fuzz(data: bytes, choice: int) -> None:
        library_outcome(workdir, data, choice)

    fuzz()


# ---- specs, compiled and run -------------------------------------------------------------------
#: (folder, text) of each spec seed: the shipped specs and the good corpus.
SPEC_SEEDS = [(p.parent.relative_to(ROOT).as_posix(), p.read_bytes()) for p in [*SPECS, *GOOD]]
FORMATIONS = "specs/formations"
GRAMMAR_CHARS = '{}()[],:=-><!+*/#._"\n\t \\0123456789aAzZ_\u00e9\u00a0\ufeff\r'
_TOP = re.compile(rb"^(use|agent|target|behavior|controller|joint|group|transitions)\b", re.M)


def _declarations(text: bytes) -> list[bytes]:
    starts = [m.start() for m in _TOP.finditer(text)]
    return [text[a:b].rstrip() for a, b in zip(starts, [*starts[1:], len(text)], strict=False)]


DECLARATIONS = sorted({d for _, text in SPEC_SEEDS for d in _declarations(text)})
SPEC_TOKENS = sorted(
    set(re.findall(r'"([a-z_]+)"', grammar_text()))
    | {
        "{",
        "}",
        "(",
        ")",
        ",",
        ":",
        "=",
        "->",
        ".",
        "_",
        "<",
        "<=",
        ">",
        ">=",
        "==",
        "!=",
        "+",
        "-",
        "*",
        "/",
        "#c\n",
        "0",
        "1",
        "2",
        "0.5",
        "1e3",
        '"HomeBase"',
        '"robot.hitab"',
        '""',
    }
    | set(
        re.findall(r"\b[A-Z][A-Za-z0-9_]*\b", "\n".join(t.decode("utf-8") for _, t in SPEC_SEEDS))
    )
)


@st.composite
def spec_mutants(draw: st.DrawFn) -> tuple[str, bytes]:
    """A seed spec cut, edited, shuffled or re-encoded, in its seed's folder."""
    folder, text = draw(st.sampled_from(SPEC_SEEDS))
    seed = [text]
    return folder, draw(
        st.one_of(
            truncated(seed), char_edits(seed, GRAMMAR_CHARS), line_edits(seed), re_encoded(seed)
        )
    )


@st.composite
def spliced_declarations(draw: st.DrawFn) -> tuple[str, bytes]:
    """Whole declarations of real specs in any number and order: these often validate, so
    the compiler and the runtime get fuzzed."""
    decls = draw(st.lists(st.sampled_from(DECLARATIONS), max_size=30))
    return FORMATIONS, b"hitab 1\n" + b"\n".join(decls)


def spec_inputs() -> st.SearchStrategy[tuple[str, bytes]]:
    junk = st.one_of(
        st.binary(max_size=400).map(lambda b: b"hitab 1\n" + b),
        token_soup(SPEC_TOKENS, [" ", "\n"]).map(lambda b: b"hitab 1\n" + b),
    )
    return st.one_of(spec_mutants(), spliced_declarations(), junk.map(lambda b: (FORMATIONS, b)))


def test_fuzzed_specs_that_validate_compile_to_a_library_that_loads_and_runs(workdir: Path) -> None:
    @QUICK_RUN
    @given(spec=spliced_declarations(), choice=st.integers(0, 30))
    def fuzz(spec: tuple[str, bytes], choice: int) -> None:
        spec_outcome(workdir, *spec, choice)

    fuzz()


# ---- the long runs: `make fuzz` ----------------------------------------------------------------
def long_run(kind: str, fuzz: Callable[[], None]) -> None:
    before, passed, start = TRIED[kind], PASSED[kind], time.perf_counter()
    fuzz()
    tried = TRIED[kind] - before
    print(
        f"\nfuzz {kind}: {tried} inputs in {time.perf_counter() - start:.0f} s, "
        f"{PASSED[kind] - passed} of them loaded and ran"
    )
    assert tried >= EXAMPLES


@pytest.mark.slow
def test_long_fuzz_of_specs(workdir: Path) -> None:
    @LONG_RUN
    @given(spec=spec_inputs(), choice=st.integers(0, 30))
    def fuzz(spec: tuple[str, bytes], choice: int) -> None:
        spec_outcome(workdir, *spec, choice)

    long_run("spec", fuzz)


@pytest.mark.slow
def test_long_fuzz_of_demonstrations(
    workdir: Path, column: dict[str, Any], demo_seeds: Seeds
) -> None:
    @LONG_RUN
    @given(data=demo_inputs(demo_seeds), choice=st.integers(0, 30))
    def fuzz(data: bytes, choice: int) -> None:
        demo_outcome(workdir, column, data, choice)

    long_run("demo", fuzz)


@pytest.mark.slow
def test_long_fuzz_of_libraries(workdir: Path, library_seeds: list[str]) -> None:
    seeds = [s.encode("utf-8") for s in library_seeds]

    @LONG_RUN
    @given(
        data=library_text_inputs(seeds) | structure_mutations(library_seeds),
        choice=st.integers(0, 30),
    )
    def fuzz(data: bytes, choice: int) -> None:
        library_outcome(workdir, data, choice)

    long_run("library", fuzz)


# ---- regressions: every crash the fuzzers found stays fixed -------------------------------------
REGRESSIONS = sorted((CORPUS / "regressions").glob("*"))


@pytest.mark.parametrize("path", REGRESSIONS, ids=lambda p: p.name)
def test_fuzz_regressions(path: Path, workdir: Path, column: dict[str, Any]) -> None:
    data = path.read_bytes()
    if path.suffix == ".json":
        library_outcome(workdir, data)
    elif path.suffix == ".csv":
        demo_outcome(workdir, column, data)
    else:
        spec_outcome(workdir, FORMATIONS, data)
