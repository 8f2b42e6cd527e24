"""Hostile input and failure: limits (deep nesting, long lines, long include chains, deep and
wide behaviors, huge demonstration files), odd encodings with exact positions, outputs that
survive a failure at any moment of writing, and library files that cannot run code."""

from __future__ import annotations

import ast
import errno
import json
import os
import pickle
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from conftest import CORPUS, ROOT, run_cli, typed

from hitabc.compiler import compile_program
from hitabc.compiler.pipeline import library_from
from hitabc.core import fileio
from hitabc.core.diagnostics import render_text
from hitabc.core.errors import Diagnostic, HitabError, LibraryError
from hitabc.learning.samples import load_demos, read_demo_file
from hitabc.learning.train import train_library
from hitabc.library import (
    MAX_HIERARCHY_DEPTH,
    MAX_HIERARCHY_PATHS,
    check_library,
    dumps,
    load_library,
    save_library,
)
from hitabc.model.check import check
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.simulate import simulate

COLUMN = ROOT / "specs" / "formations" / "column.hitab"
TRAINER_COLUMN = ROOT / "specs" / "formations" / "trainer" / "column.hitab"

ROBOT = """hitab 1
agent Robot {
    atomic  Forward, Stop
    feature DistanceTo(X)
}
target Goal = marker "HomeBase"
"""
DEMO_HEADER = "behavior,episode,step,agent,state,next_state,kind,DistanceTo(X)\n"


@pytest.fixture(scope="module")
def column() -> dict[str, Any]:
    return library_from(str(COLUMN)).to_json()


@pytest.fixture(scope="module")
def demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a demonstration recorded by the scripted trainer of the column."""
    folder = tmp_path_factory.mktemp("demos")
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
        str(folder / "AlignFront.csv"),
    )
    assert result.exit_code == 0, result.output
    return folder


def checked(path: Path) -> list[Diagnostic]:
    """Validate a spec, and compile and run it for 3 ticks when it is valid. Anything but
    success or our diagnostics (RecursionError, MemoryError, ...) fails the test."""
    result = check([str(path)])
    render_text(result.diagnostics, result.sources)
    if result.ok:
        lib = compile_program(result.program)
        check_library(json.loads(dumps(lib)), str(path))
        program = RuntimeProgram(typed(lib))
        for entry in sorted(lib["entries"])[:1]:
            simulate(program, entry, {}, 3)
    return result.errors


def go_when(condition: str) -> str:
    return (
        ROBOT
        + f"""behavior Go for Robot {{
    states   Forward, Done
    features DistanceTo(Goal)
    transitions {{
        Start   -> Forward
        Forward -> Done when {condition}
    }}
}}
"""
    )


# ---- limits of specs -------------------------------------------------------------------------
def test_ten_thousand_parentheses_are_one_condition(tmp_path: Path) -> None:
    path = tmp_path / "parens.hitab"
    path.write_text(go_when("(" * 10_000 + "DistanceTo(Goal) < 1" + ")" * 10_000))
    assert checked(path) == []


@pytest.mark.parametrize(
    "condition",
    [
        "not " * 10_000 + "DistanceTo(Goal) < 1",
        " + ".join(["DistanceTo(Goal)"] * 10_000) + " < 1",
        " and ".join(["DistanceTo(Goal) < 1"] * 10_000),
    ],
    ids=["not", "plus", "and"],
)
def test_ten_thousand_levels_of_a_condition_stop_with_a_diagnostic(
    condition: str, tmp_path: Path
) -> None:
    path = tmp_path / "deep.hitab"
    path.write_text(go_when(condition))
    [error] = checked(path)
    assert (error.code, error.span.line, error.span.col) == ("E034", 12, 9)
    assert "nested deeper than" in error.message


@pytest.mark.parametrize(
    "line,errors",
    [
        ("# " + "x" * 1_000_000, []),
        ('target Far = marker "' + "x" * 1_000_000 + '"', []),
        ("target T" + "x" * 1_000_000 + " = self", []),
        ("@" * 1_000_000, [("E002", 7, 1)]),
        ("target T = self " + "x" * 1_000_000, [("E001", 7, 17)]),
    ],
    ids=["comment", "string", "name", "junk", "junk-after-a-declaration"],
)
def test_a_one_megabyte_line(line: str, errors: list[tuple[str, int, int]], tmp_path: Path) -> None:
    path = tmp_path / "long.hitab"
    path.write_text(
        ROBOT + line + "\nbehavior B for Robot {\n states Forward\n features DistanceTo(Goal)\n}\n"
    )
    assert [(d.code, d.span.line, d.span.col) for d in checked(path)] == errors


def test_a_chain_of_a_hundred_includes_stops_where_it_is_too_deep(tmp_path: Path) -> None:
    for i in range(100):
        use = f'use "f{i + 1}.hitab"\n' if i < 99 else ""
        (tmp_path / f"f{i}.hitab").write_text(f"hitab 1\n{use}")
    [error] = checked(tmp_path / "f0.hitab")
    assert error.code == "E033"
    assert (Path(error.span.file).name, error.span.line, error.span.col) == ("f32.hitab", 2, 5)


def chain_of_behaviors(n: int) -> str:
    """Behavior B0 has the state B1, which has B2, ... down to B{n-1}, which moves."""
    decls = [ROBOT]
    for i in range(n):
        inner = f"B{i + 1}" if i < n - 1 else "Forward"
        decls.append(
            f"behavior B{i} for Robot {{\n    states {inner}, Done\n    features "
            f"DistanceTo(Goal)\n    transitions {{\n        Start -> {inner}\n    }}\n}}"
        )
    return "\n".join(decls) + "\n"


def test_a_hierarchy_of_two_hundred_behaviors_validates_compiles_and_runs(tmp_path: Path) -> None:
    path = tmp_path / "deep.hitab"
    path.write_text(chain_of_behaviors(200))
    assert checked(path) == []
    program = RuntimeProgram(library_from(str(path)))
    assert program.depth == 200


def test_a_hierarchy_too_deep_to_run_is_refused_before_the_run(tmp_path: Path) -> None:
    path = tmp_path / "deeper.hitab"
    path.write_text(chain_of_behaviors(MAX_HIERARCHY_DEPTH + 100))
    assert check([str(path)]).ok  # legal in the language...
    with pytest.raises(LibraryError, match="levels deep; the limit is"):
        library_from(str(path)).to_json()  # ...but not what the runtime can run


def test_five_thousand_states_in_one_behavior(tmp_path: Path) -> None:
    states = ", ".join(f"S{i} = Forward" for i in range(5000))
    rules = "\n".join(f"        S{i} -> S{i + 1} when DistanceTo(Goal) > {i}" for i in range(4999))
    path = tmp_path / "wide.hitab"
    path.write_text(
        ROBOT + f"behavior Wide for Robot {{\n    states {states}, Done\n"
        f"    features DistanceTo(Goal)\n    transitions {{\n        Start -> S0\n"
        f"{rules}\n    }}\n}}\n"
    )
    # CPU time, not the wall clock: a guard against a quadratic path or a hang that holds on
    # a loaded machine (the speeds themselves are measured in benchmarks/).
    start = time.process_time()
    assert checked(path) == []
    assert time.process_time() - start < 30


# ---- limits of libraries ---------------------------------------------------------------------
def _chain_library(column: dict[str, Any], n: int, fan: int = 1) -> dict[str, Any]:
    """The column library with n more agent instances, each running the next one `fan`
    times over (fan > 1: a diamond lattice, each level doubling the paths through it)."""
    lib = json.loads(dumps(column))
    first = len(lib["instances"])
    lib["behaviors"]["Chain"] = {
        "owner": "Robot",
        "owner_kind": "agent",
        "params": [],
        "start": "Start",
        "states": ["Start", *(f"Sub{k}" for k in range(fan))],
        "state_calls": {},
        "features": [],
        "feature_types": [],
        "transitions": {},
    }
    for i in range(n):
        child = first + i + 1 if i < n - 1 else first + 1
        states = [{"name": "Start", "kind": "start"}]
        states += (
            [{"name": f"Sub{k}", "kind": "behavior", "instance": child} for k in range(fan)]
            if i < n - 1
            else [{"name": f"Sub{k}", "kind": "start"} for k in range(fan)]
        )
        lib["instances"].append(
            {
                "id": first + i,
                "name": f"Chain{i}",
                "behavior": "Chain",
                "owner": "Robot",
                "owner_kind": "agent",
                "bindings": {},
                "states": states,
                "features": [],
            }
        )
    lib["entries"]["Chain"] = first
    return lib


def test_a_library_hierarchy_deeper_than_the_limit_is_refused(column: dict[str, Any]) -> None:
    check_library(_chain_library(column, 50))
    with pytest.raises(LibraryError, match="levels deep"):
        check_library(_chain_library(column, 5000))


def test_a_library_hierarchy_with_too_many_paths_is_refused_at_once(column: dict[str, Any]) -> None:
    lib = _chain_library(column, 60, fan=2)  # 2**60 paths: a walk of it would never end
    start = time.process_time()
    with pytest.raises(LibraryError, match=f"more than {MAX_HIERARCHY_PATHS} paths"):
        check_library(lib)
    assert time.process_time() - start < 5


def test_a_library_controller_under_itself_is_refused(column: dict[str, Any]) -> None:
    lib = json.loads(dumps(column))
    lib["controllers"]["Line"]["groups"][2].update(type="Line", type_kind="controller")
    with pytest.raises(LibraryError, match="stands under itself"):
        check_library(lib)


@pytest.mark.parametrize("value", ["1" * 5000, "1" + "0" * 400 + ".5e99999", "-" + "9" * 5000])
def test_huge_numbers_in_a_library_are_refused(
    value: str, column: dict[str, Any], tmp_path: Path
) -> None:
    path = tmp_path / "huge.json"
    path.write_text(
        dumps(column).replace('"schema_version": 2', f'"schema_version": 2, "x": {value}', 1)
    )
    with pytest.raises(LibraryError) as info:
        load_library(path)
    assert info.value.diagnostics[0].code == "E050"


def test_a_one_megabyte_string_in_a_library_loads(column: dict[str, Any], tmp_path: Path) -> None:
    lib = json.loads(dumps(column))
    lib["instances"][0]["name"] = "x" * 1_000_000
    save_library(lib, tmp_path / "long.json")
    assert load_library(tmp_path / "long.json")["instances"][0]["name"] == "x" * 1_000_000


# ---- limits of demonstrations ----------------------------------------------------------------
def test_a_hundred_thousand_demonstration_rows_load_and_train_in_seconds(
    column: dict[str, Any], tmp_path: Path
) -> None:
    rows = [DEMO_HEADER]
    for i in range(100_000):
        d = (i * 7919 % 10_000) / 1000
        rows.append(
            f"GotoAvoid,{i // 100},{i % 100},0,MoveToward,"
            f"{'Done' if d < 1.6 else 'MoveToward'},switch,{d}\n"
        )
    (tmp_path / "big.csv").write_text("".join(rows))
    start = time.process_time()
    demos = load_demos([tmp_path / "big.csv"], typed(column))
    assert len(demos.samples["GotoAvoid"]) == 100_000
    assert time.process_time() - start < 20
    trained = train_library(typed(column), [tmp_path / "big.csv"]).to_json()
    assert trained["training"]["samples"]["GotoAvoid"] == {"MoveToward": 100_000}
    assert time.process_time() - start < 40


def test_a_one_megabyte_cell_is_a_malformed_row(column: dict[str, Any], tmp_path: Path) -> None:
    (tmp_path / "long.csv").write_text(
        DEMO_HEADER + "GotoAvoid,0,0,0,Start,Done,switch," + "1" * 1_000_000 + "\n"
    )
    _, diags = read_demo_file(tmp_path / "long.csv", typed(column))
    assert [(d.code, d.span.line) for d in diags] == [("E069", 2)]


def test_a_value_too_large_to_learn_is_reported_at_its_row(
    column: dict[str, Any], tmp_path: Path
) -> None:
    regression = CORPUS / "regressions" / "demo_value_too_large_for_the_learner.csv"
    with pytest.raises(HitabError) as info:
        train_library(typed(column), [regression]).to_json()
    assert [(d.code, d.span.file, d.span.line) for d in info.value.diagnostics] == [
        ("E066", str(regression), 3)
    ]


# ---- encodings and positions -----------------------------------------------------------------
SPEC = (
    b"hitab 1\nagent Robot {\n\tatomic  Forward\n\tfeature DistanceTo(X)\n}\n"
    b"behavior B for Robot {\n\tstates\tForward, Nope\n}\n"
)
BOM = b"\xef\xbb\xbf"


@pytest.mark.parametrize(
    "data,where",
    [
        (SPEC, ("E012", 7, 18)),
        (BOM + SPEC, ("E012", 7, 18)),
        (SPEC.replace(b"\n", b"\r\n"), ("E012", 7, 18)),
        (SPEC.replace(b"\n", b"\r"), ("E012", 7, 18)),
        (BOM + SPEC.replace(b"\n", b"\r\n").replace(b"\t", b"\t\t"), ("E012", 7, 20)),
        (SPEC.replace(b"Nope", b"N\xe9pe"), ("E003", 7, 19)),
        (BOM + SPEC.replace(b"\n", b"\r\n").replace(b"Nope", b"N\xe9pe"), ("E003", 7, 19)),
        (SPEC.replace(b"Nope", b"Nope @"), ("E002", 7, 23)),
        ("hitab 1\n# caf\u00e9 \u2603\nagent R {\n\tatomic Nope\n}\n".encode(), ("E025", 4, 9)),
    ],
    ids=[
        "plain",
        "bom",
        "crlf",
        "cr",
        "bom-crlf-tabs",
        "latin-1",
        "bom-crlf-latin-1",
        "syntax",
        "non-ascii-before",
    ],
)
def test_spec_positions_survive_encodings(
    data: bytes, where: tuple[str, int, int], tmp_path: Path
) -> None:
    path = tmp_path / "spec.hitab"
    path.write_bytes(data)
    errors = check([str(path)]).errors
    assert [(d.code, d.span.line, d.span.col) for d in errors] == [where]


def test_a_caret_under_a_tab_indented_line_keeps_the_tabs(tmp_path: Path) -> None:
    path = tmp_path / "spec.hitab"
    path.write_bytes(SPEC.replace(b"\n", b"\r\n"))
    result = check([str(path)])
    text = render_text(result.diagnostics, result.sources)
    assert "\tstates\tForward, Nope\n" in text and "| \t      \t         ^~~~" in text
    assert "\r" not in text


DEMO = (
    DEMO_HEADER + "GotoAvoid,0,0,0,Start,MoveToward,switch,8.5\n"
    "GotoAvoid,0,1,0,MoveToward,Nope,switch,0.9\n"
).encode()


@pytest.mark.parametrize(
    "data,where",
    [
        (DEMO, ("E064", 3, 6)),
        (BOM + DEMO, ("E064", 3, 6)),
        (DEMO.replace(b"\n", b"\r\n"), ("E064", 3, 6)),
        (DEMO.replace(b"\n", b"\r"), ("E064", 3, 6)),
        (DEMO.replace(b"Nope", b"\tNope\t"), ("E064", 3, 6)),
        (DEMO.replace(b"Nope", b"N\xe9pe"), ("E003", 3, 29)),
        (BOM + DEMO.replace(b"\n", b"\r\n").replace(b"Nope", b"N\xe9pe"), ("E003", 3, 29)),
        (DEMO.decode().encode("utf-16"), ("E003", 1, 1)),
    ],
    ids=["plain", "bom", "crlf", "cr", "tabs", "latin-1", "bom-crlf-latin-1", "utf-16"],
)
def test_demonstration_positions_survive_encodings(
    data: bytes, where: tuple[str, int, int], column: dict[str, Any], tmp_path: Path
) -> None:
    path = tmp_path / "demo.csv"
    path.write_bytes(data)
    _, diags = read_demo_file(path, typed(column))
    assert [(d.code, d.span.line, d.span.col) for d in diags] == [where]


@pytest.mark.parametrize(
    "data,where",
    [
        (b'{\n  "a" 1}', (2, 7)),
        (BOM + b'{\r\n  "a" 1}', (2, 7)),
        (b'{\n\t"a":\t"caf\xc3\xa9 \xff"}', (2, 13)),
        (BOM + b'{\r\n\t"a": \xe9}', (2, 7)),
    ],
    ids=["plain", "bom-crlf", "tabs-latin-1", "bom-latin-1"],
)
def test_library_positions_survive_encodings(
    data: bytes, where: tuple[int, int], tmp_path: Path
) -> None:
    path = tmp_path / "lib.json"
    path.write_bytes(data)
    with pytest.raises(LibraryError) as info:
        load_library(path)
    assert [(d.code, d.span.line, d.span.col) for d in info.value.diagnostics] == [("E050", *where)]


def test_a_library_with_a_byte_order_mark_and_crlf_loads(
    column: dict[str, Any], tmp_path: Path
) -> None:
    path = tmp_path / "lib.json"
    path.write_bytes(BOM + dumps(column).replace("\n", "\r\n").encode())
    assert load_library(path) == column


# ---- nothing lost: a failure while writing leaves the previous output ------------------------
PREVIOUS = b"the previous output\n"


class _FailingFile:
    """A file whose n-th write writes half its data and then fails."""

    def __init__(self, fh: Any, failure: BaseException, at: int) -> None:
        self._fh, self._failure, self._left = fh, failure, at

    def write(self, data: Any) -> int:
        self._left -= 1
        if self._left == 0:
            self._fh.write(data[: len(data) // 2])
            self._fh.flush()
            raise self._failure
        return self._fh.write(data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._fh, name)

    def __enter__(self) -> _FailingFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self._fh.close()


class _FailingOS:
    """Stands in for the `os` module of hitabc.core.fileio: the rename, or the n-th write to a
    file opened through it, fails."""

    def __init__(self, failure: str, at: int) -> None:
        self.failure, self.at = failure, at

    def __getattr__(self, name: str) -> Any:
        return getattr(os, name)

    def replace(self, src: str, dst: str) -> None:
        if self.failure == "rename":
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        os.replace(src, dst)

    def fdopen(self, fd: int, *args: Any, **kwargs: Any) -> Any:
        fh = os.fdopen(fd, *args, **kwargs)
        return (
            fh
            if self.failure in ("rename", "none")
            else _FailingFile(fh, FAILURES[self.failure](), self.at)
        )


FAILURES: dict[str, Callable[[], BaseException]] = {
    "midway": lambda: TypeError("Object of type 'set' is not JSON serializable"),
    "interrupt": KeyboardInterrupt,
    "disk-full": lambda: OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)),
}
#: failure -> exit code: 1 our diagnostic (the file could not be written), 3 internal error
#: (a bug of ours), 130 interrupted.
EXIT = {"none": 0, "rename": 1, "midway": 3, "interrupt": 130, "disk-full": 1}

# (command line with OUT for the output file, output name, which write fails)
WRITERS: dict[str, tuple[list[str], str, int]] = {
    "compile": (["compile", str(COLUMN), "-o", "OUT"], "lib.json", 1),
    "train": (["train", str(COLUMN), "--demos", "DEMOS", "-o", "OUT"], "trained.json", 1),
    "demonstrate": (
        [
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
            "60",
            "-o",
            "OUT",
        ],
        "demo.csv",
        2,
    ),
    "run-trace": (
        [
            "run",
            str(TRAINER_COLUMN),
            "-b",
            "Column",
            "--agents",
            "Mid=2",
            "--steps",
            "10",
            "-q",
            "--trace",
            "OUT",
        ],
        "trace.csv",
        8,
    ),
    "run-plot": (
        [
            "run",
            str(TRAINER_COLUMN),
            "-b",
            "Column",
            "--agents",
            "Mid=2",
            "--steps",
            "5",
            "-q",
            "--plot",
            "OUT",
        ],
        "plot.png",
        1,
    ),
    "render": (["render", str(COLUMN), "--behavior", "FormCol", "-o", "OUT"], "formcol.dot", 1),
}


def _failing_savefig(failure: str) -> Callable[..., None]:
    """matplotlib writes by file name: it writes half a picture, then fails."""

    def savefig(self: Any, fname: str, **kwargs: Any) -> None:
        Path(fname).write_bytes(b"\x89PNG half a pic")
        raise FAILURES[failure]()

    return savefig


@pytest.mark.parametrize("failure", sorted(EXIT))
@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_a_failed_write_leaves_the_previous_output_and_no_temporary_file(
    writer: str, failure: str, demos: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    args, name, at = WRITERS[writer]
    out = tmp_path / name
    out.write_bytes(PREVIOUS)
    monkeypatch.setattr(fileio, "os", _FailingOS(failure, at))
    if writer == "run-plot" and failure in FAILURES:
        import matplotlib.figure

        monkeypatch.setattr(matplotlib.figure.Figure, "savefig", _failing_savefig(failure))
    result = run_cli(*[{"OUT": str(out), "DEMOS": str(demos)}.get(a, a) for a in args])
    assert result.exit_code == EXIT[failure], result.output
    assert "Traceback" not in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [name], "a temporary file was left"
    if failure == "none":
        assert out.read_bytes() != PREVIOUS
        return
    assert out.read_bytes() == PREVIOUS
    if failure == "disk-full":
        assert "No space left on device" in result.output
    if failure == "interrupt":
        assert "interrupted" in result.output


def test_a_library_that_cannot_be_serialised_leaves_the_previous_file(
    column: dict[str, Any], tmp_path: Path
) -> None:
    out = tmp_path / "lib.json"
    out.write_bytes(PREVIOUS)
    with pytest.raises(TypeError):
        save_library({**column, "surprise": {1, 2}}, out)
    assert out.read_bytes() == PREVIOUS and sorted(tmp_path.iterdir()) == [out]


def test_a_plot_into_a_missing_folder_fails_before_the_run(tmp_path: Path) -> None:
    result = run_cli(
        "run",
        str(TRAINER_COLUMN),
        "-b",
        "Column",
        "--steps",
        "5",
        "-q",
        "--plot",
        str(tmp_path / "nowhere" / "plot.png"),
    )
    assert result.exit_code == 1 and "cannot write" in result.output
    assert "after" not in result.output  # no run summary: it stopped before running


# ---- library files cannot run code -----------------------------------------------------------
def _payloads(marker: Path) -> list[str]:
    """Strings that would create `marker` if anything evaluated, unpickled or loaded them."""
    evil = pickle.dumps(_Touch(str(marker)), protocol=0).decode("latin-1")
    return [
        f"__import__('pathlib').Path({str(marker)!r}).write_text('pwned')",
        f"exec(\"open({str(marker)!r}, 'w')\")",
        evil,
        f"!!python/object/apply:os.system ['touch {marker}']",
        f"$(touch {marker})",
        f"`touch {marker}`",
    ]


class _Touch:
    """A pickle payload: unpickling it would create the file."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self) -> tuple[Any, ...]:
        return (Path.touch, (Path(self.path),))


def _poison_free_text(lib: dict[str, Any], payloads: list[str]) -> dict[str, Any]:
    """Payloads wherever the library holds free text (names shown to people, labels,
    versions, sources, marker names) and under keys that some loaders treat specially."""
    lib = json.loads(dumps(lib))
    lib["hitabc_version"] = payloads[0]
    lib["sources"] = payloads
    for i, inst in enumerate(lib["instances"]):
        inst["name"] = payloads[i % len(payloads)]
        for f in inst["features"]:
            f["label"] = payloads[-1]
    for t in lib["targets"].values():
        if t["kind"] == "marker":
            t["name"] = payloads[2]
    for b in lib["behaviors"].values():
        b["state_calls"] = {s: payloads[1] for s in b["state_calls"]}
    for key in (
        "__reduce__",
        "__class__",
        "__init__",
        "py/object",
        "py/reduce",
        "$type",
        "!!python/object",
    ):
        lib[key] = {"py/function": "os.system", "py/tuple": payloads, "args": payloads}
    return lib


def _poison_everything(lib: dict[str, Any], payload: str) -> Any:
    """Every string of the library, keys included, replaced by the payload."""
    if isinstance(lib, dict):
        return {f"{payload}{i}": _poison_everything(v, payload) for i, v in enumerate(lib.values())}
    if isinstance(lib, list):
        return [_poison_everything(v, payload) for v in lib]
    return payload if isinstance(lib, str) else lib


def test_a_crafted_library_cannot_run_code(
    demos: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "PWNED"
    payloads = _payloads(marker)
    trained = train_library(typed(library_from(str(TRAINER_COLUMN))), [demos]).to_json()
    poisoned = tmp_path / "poisoned.json"
    poisoned.write_text(json.dumps(_poison_free_text(trained, payloads)))
    modules = set(sys.modules)
    lib = load_library(poisoned)  # free text may be anything: it loads...
    program = RuntimeProgram(typed(lib))
    simulate(program, "Column", {"Mid": 2}, 5)  # ... and runs, and nothing is evaluated
    for args in (
        ["tree", str(poisoned)],
        ["explain", str(poisoned)],
        ["render", str(poisoned), "--hierarchy"],
        ["run", str(poisoned), "-b", "Column", "--steps", "5", "-q"],
        ["train", str(poisoned), "--demos", str(demos), "-o", "re.json"],
    ):
        result = run_cli(*args)
        assert result.exit_code == 0, (args, result.output)
    for i, payload in enumerate(payloads):
        everywhere = tmp_path / f"everywhere{i}.json"
        everywhere.write_text(json.dumps(_poison_everything(trained, payload)))
        with pytest.raises(LibraryError):
            load_library(everywhere)
        assert run_cli("run", str(everywhere), "-b", "Column").exit_code == 1
    assert not marker.exists()
    assert not {"os.system", "pickle", "yaml"} & (set(sys.modules) - modules)


# ---- no module of ours can run code from data --------------------------------------------------
#: Imports that load code or objects from data, and the one module allowed each.
RISKY_IMPORTS = {
    "pickle": {"hitabc/syntax/ast_cache.py"},
    "cPickle": set(),
    "marshal": {"hitabc/core/records.py"},
    "shelve": set(),
    "dill": set(),
    "cloudpickle": set(),
    "jsonpickle": set(),
    "yaml": set(),
    "importlib": {"runtime/primitives.py"},
}
#: importlib.resources only reads package data files (the grammar).
SAFE_SUBMODULES = {"importlib.resources"}
#: Functions that run code, however they are reached (eval(...), builtins.eval(...)).
RISKY_CALLS = {"eval", "exec", "__import__", "import_module", "run_path", "run_module"}
#: Bare calls only: compile(...) is the builtin, Compiler(...).compile() is ours.
RISKY_BUILTINS = {"compile"}
#: The cache folder's readers (hitabc/core/cache.py: the user's own folder, refused when anyone
#: else can write it, as Lark's pickled tables in the same folder and the interpreter's
#: __pycache__ are trusted): the node classes' methods, compiled from source hitabc generates
#: from its own declarations and kept marshalled; the parsed trees of the command line, kept
#: pickled. No input (spec, library, CSV) reaches either.
CACHE_READERS = {
    "hitabc/core/records.py": {"exec", "compile", "marshal.loads"},
    "hitabc/syntax/ast_cache.py": {"pickle.loads"},
}
#: x.load(...) and x.loads(...) of these modules unpickle (numpy's with allow_pickle).
UNPICKLERS = {
    "pickle",
    "marshal",
    "shelve",
    "dill",
    "cloudpickle",
    "jsonpickle",
    "yaml",
    "joblib",
    "np",
    "numpy",
}


def _sources() -> list[Path]:
    return sorted([*(ROOT / "hitabc").rglob("*.py"), *(ROOT / "runtime").rglob("*.py")])


def _risky(text: str, rel: str) -> list[str]:
    """Where the source `text` of module `rel` imports or calls something that loads code."""
    found = []
    for node in ast.walk(ast.parse(text)):
        names = (
            [a.name for a in node.names]
            if isinstance(node, ast.Import)
            else [node.module or ""]
            if isinstance(node, ast.ImportFrom)
            else []
        )
        for name in names:
            top = name.split(".")[0]
            if (
                top in RISKY_IMPORTS
                and rel not in RISKY_IMPORTS[top]
                and not (
                    name in SAFE_SUBMODULES
                    or (
                        isinstance(node, ast.ImportFrom)
                        and name == "importlib"
                        and all(f"importlib.{a.name}" in SAFE_SUBMODULES for a in node.names)
                    )
                )
            ):
                found.append(f"{rel}:{node.lineno}: imports {name}")
        if isinstance(node, ast.Call):
            fn = node.func
            bare = isinstance(fn, ast.Name)
            name = fn.id if bare else (fn.attr if isinstance(fn, ast.Attribute) else "")
            owner = (
                fn.value.id
                if isinstance(fn, ast.Attribute) and isinstance(fn.value, ast.Name)
                else ""
            )
            risky = (
                name in RISKY_CALLS
                or (bare and name in RISKY_BUILTINS)
                or (name in ("load", "loads") and owner in UNPICKLERS)
            )
            called = f"{owner + '.' if owner else ''}{name}"
            allowed = (name == "import_module" and rel == "runtime/primitives.py") or (
                called in CACHE_READERS.get(rel, set())
            )
            if risky and not allowed:
                found.append(f"{rel}:{node.lineno}: calls {called}")
    return found


def test_no_module_loads_code_or_objects_from_data() -> None:
    sources = _sources()
    assert len(sources) > 20
    assert [
        f
        for p in sources
        for f in _risky(p.read_text(encoding="utf-8"), p.relative_to(ROOT).as_posix())
    ] == []


def test_the_one_dynamic_import_is_load_user_module_called_for_primitives_only() -> None:
    text = (ROOT / "runtime" / "primitives.py").read_text(encoding="utf-8")
    tree = ast.parse(text)
    [fn] = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef)
        and any(
            isinstance(c, ast.Call) and getattr(c.func, "attr", "") == "import_module"
            for c in ast.walk(n)
        )
    ]
    assert fn.name == "load_user_module"
    callers = [
        p.relative_to(ROOT).as_posix()
        for p in _sources()
        if "load_user_module(" in p.read_text(encoding="utf-8") and p.name != "primitives.py"
    ]
    assert callers == ["hitabc/api/library.py"]


def test_the_source_checker_sees_what_it_looks_for() -> None:
    text = (
        "import pickle\nfrom importlib import import_module\nimport yaml.loader\n"
        "x = eval('1')\nexec('x')\nbuiltins.__import__('os')\npickle.loads(b'')\n"
        "joblib.load('f')\nimport_module('m')\ncompile('1', 'f', 'eval')\n"
        "from importlib import resources\njson.loads('1')\nCompiler(p).compile()\n"
        "self.load(x)\nre.compile('x')\n"
    )
    assert [f.split(": ", 1)[1] for f in _risky(text, "hitabc/x.py")] == [
        "imports pickle",
        "imports importlib",
        "imports yaml.loader",
        "calls eval",
        "calls exec",
        "calls builtins.__import__",
        "calls pickle.loads",
        "calls joblib.load",
        "calls import_module",
        "calls compile",
    ]


# ---- regressions of the runtime ---------------------------------------------------------------
def test_an_entry_of_basic_agents_with_a_group_target_runs_without_a_controller() -> None:
    # Was an IndexError in runtime/targets.py: no agent has a controller, so no group target
    # exists; the target now reads as missing (the agent itself) and the run goes on.
    program = RuntimeProgram(library_from(str(TRAINER_COLUMN)))
    result = simulate(program, "GotoHead", {}, 3)
    assert result.agents == 1
