"""Hostile inputs through the command line (docs/reliability.md): files that are not regular
files, size caps, learned trees that are graphs or too deep, numeric options outside their
ranges, runs too large to start, and the first-day polish (output modes, `-o -`, `--json`,
colour, any output encoding, the shipped examples, `train --skip-unknown`)."""

from __future__ import annotations

import json
import os
import re
import resource
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner
from conftest import ROOT, run_cli

from hitabc.cli import cli
from hitabc.compiler.pipeline import library_from
from hitabc.core.errors import LibraryError
from hitabc.core.limits import MAX_TREE_DEPTH
from hitabc.learning.train import train_library
from hitabc.library import check_library, dumps
from hitabc.model.check import check

COLUMN = ROOT / "specs" / "formations" / "column.hitab"
TRAINER_COLUMN = ROOT / "specs" / "formations" / "trainer" / "column.hitab"
DEMOS = ROOT / "specs" / "formations" / "demos"
ALIGN_FRONT = DEMOS / "AlignFront.csv"


@pytest.fixture(autouse=True)
def _cwd_restored(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tests here work in a scratch folder (os.chdir); the next test starts where this began."""
    monkeypatch.chdir(os.getcwd())


def invoke(*args: str, env: dict[str, str] | None = None) -> Any:
    """`hitabc ARGS` in-process, as `main` would exit (usage errors: 2)."""
    return CliRunner().invoke(cli, list(args), env=env)


@pytest.fixture(scope="module")
def trained() -> dict[str, Any]:
    return train_library(library_from(str(COLUMN)), [ALIGN_FRONT])


@pytest.fixture()
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "pipe.hitab"
    os.mkfifo(path)
    return path


@pytest.fixture()
def loop(tmp_path: Path) -> Path:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.symlink_to(b)
    b.symlink_to(a)
    return a


# ---- files that are not regular files --------------------------------------------------------
def test_a_fifo_as_a_spec_fails_at_once_in_a_real_process(fifo: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "hitabc.cli", "validate", str(fifo)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1
    assert out.stderr.startswith(
        f"{fifo}: error[E006]: '{fifo}' is a FIFO (named pipe), not a regular file\n"
    )


@pytest.mark.parametrize(
    "command",
    [
        ["validate", "PATH"],
        ["compile", "PATH", "-o", "out.json"],
        ["tree", "PATH"],
        ["explain", "PATH"],
        ["render", "PATH", "-b", "FormCol"],
        ["run", "PATH", "-b", "Column", "-q"],
        ["train", str(COLUMN), "--demos", "PATH", "-o", "out.json"],
        ["score", str(COLUMN), "--demos", "PATH"],
    ],
    ids=lambda c: c[0],
)
@pytest.mark.parametrize("kind", ["fifo", "loop", "zero", "urandom"])
def test_every_file_argument_is_a_regular_file(
    command: list[str], kind: str, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    path = {
        "fifo": lambda: str(request.getfixturevalue("fifo")),
        "loop": lambda: str(request.getfixturevalue("loop")),
        "zero": lambda: "/dev/zero",
        "urandom": lambda: "/dev/urandom",
    }[kind]()
    os.chdir(tmp_path)
    result = run_cli(*[path if a == "PATH" else a for a in command])
    assert result.exit_code == 1, result.output
    expected = {
        "fifo": "is a FIFO (named pipe), not a regular file",
        "loop": "a loop of symbolic links",
        "zero": "is a character device, not a regular file",
        "urandom": "is a character device, not a regular file",
    }[kind]
    assert f"{path}: error[E006]: " in result.stderr and expected in result.stderr
    assert "internal error" not in result.stderr
    assert not (tmp_path / "out.json").exists()


@pytest.mark.parametrize(
    ("target", "message"),
    [
        ("pipe.hitab", "'{d}/pipe.hitab' is a FIFO (named pipe), not a regular file"),
        ("a.hitab", "cannot read '{d}/a.hitab': a loop of symbolic links"),
        ("/dev/urandom", "'/dev/urandom' is a character device, not a regular file"),
        ("sub", "'{d}/sub' is a directory"),
    ],
)
def test_an_include_that_is_no_regular_file_is_e010_at_the_use(
    target: str, message: str, tmp_path: Path
) -> None:
    os.mkfifo(tmp_path / "pipe.hitab")
    (tmp_path / "a.hitab").symlink_to(tmp_path / "b.hitab")
    (tmp_path / "b.hitab").symlink_to(tmp_path / "a.hitab")
    (tmp_path / "sub").mkdir()
    spec = tmp_path / "root.hitab"
    spec.write_text(f'hitab 1\nuse "{target}"\n')
    (d,) = check([str(spec)]).diagnostics
    assert (d.code, d.span.line, d.span.col) == ("E010", 2, 5)
    assert d.message == message.format(d=tmp_path)


def test_a_spec_can_come_from_stdin() -> None:
    result = CliRunner().invoke(cli, ["validate", "-"], input=COLUMN.read_text())
    # The column includes line.hitab relative to the working directory: not found here.
    assert result.exit_code == 1 and "-:5:5: error[E010]: included file 'line.hitab'" in (
        result.output
    )
    result = CliRunner().invoke(cli, ["validate", "-"], input="hitab 1\n")
    assert (result.exit_code, result.output) == (0, "-: ok\n")


# ---- size caps -------------------------------------------------------------------------------
def test_the_spec_cap_is_raised_by_its_variable(tmp_path: Path) -> None:
    spec = tmp_path / "big.hitab"
    spec.write_text("hitab 1\n" + "# a comment\n" * 100)
    result = invoke("validate", str(spec), env={"HITABC_MAX_SPEC_BYTES": "1K"})
    assert result.exit_code == 1
    assert f"{spec}:1:1: error[E004]: the spec is larger than the limit of 1024 bytes" in (
        result.output
    )
    assert "set HITABC_MAX_SPEC_BYTES to raise the limit" in result.output
    result = invoke("validate", str(spec), env={"HITABC_MAX_SPEC_BYTES": "2K"})
    assert result.exit_code == 0, result.output


def test_a_stream_over_the_cap_is_cut_while_reading() -> None:
    result = CliRunner().invoke(
        cli, ["validate", "-"], input="#" * 5000, env={"HITABC_MAX_SPEC_BYTES": "4096"}
    )
    assert "error[E004]: the spec is larger than the limit of 4096 bytes" in result.output


def test_the_library_and_demonstration_caps(tmp_path: Path, trained: dict[str, Any]) -> None:
    lib = tmp_path / "lib.json"
    lib.write_text(dumps(trained))
    result = invoke("explain", str(lib), env={"HITABC_MAX_LIBRARY_BYTES": "1000"})
    assert "error[E050]: the library is larger than the limit of 1000 bytes" in result.output
    result = invoke(
        "score", str(lib), "--demos", str(ALIGN_FRONT), env={"HITABC_MAX_DEMO_BYTES": "100"}
    )
    assert "error[E004]: the demonstration file is larger than the limit of 100 bytes" in (
        result.output
    )


def test_a_cap_that_is_no_size_is_a_usage_error() -> None:
    result = invoke("validate", str(COLUMN), env={"HITABC_MAX_SPEC_BYTES": "lots"})
    assert result.exit_code == 1
    assert "error[E071]: HITABC_MAX_SPEC_BYTES='lots' is not a size" in result.output


# ---- learned trees: shape before use -----------------------------------------------------------
def _with_tree(trained: dict[str, Any], left: list[int], right: list[int]) -> dict[str, Any]:
    lib = trained.to_json()
    slot = next(
        s
        for s in lib["behaviors"]["AlignFront"]["transitions"].values()
        if s.get("learner") == "tree"
    )
    n = len(left)
    inner = [lo >= 0 for lo in left]
    slot.update(
        children_left=left,
        children_right=right,
        feature=[0 if i else -2 for i in inner],
        threshold=[0.5 if i else -2.0 for i in inner],
        node_class=[0] * n,
        node_samples=[1] * n,
    )
    return lib


def test_a_tree_whose_nodes_share_children_is_refused(
    trained: dict[str, Any], tmp_path: Path
) -> None:
    # 64 nodes, each splitting into the next twice: 2**63 paths from the root.
    n = 64
    left = [i + 1 for i in range(n - 1)] + [-1]
    lib = _with_tree(trained, left, list(left))
    path = tmp_path / "dag.json"
    path.write_text(dumps(lib))
    for command in (["explain", str(path)], ["render", str(path), "-b", "AlignFront"]):
        result = run_cli(*command)
        assert result.exit_code == 1
        assert (
            "error[E050]: behavior 'AlignFront', state 'Start': tree node 1 has two parents "
            "(0 and 0): a tree's nodes share no children"
        ) in result.stderr


def test_a_hundred_thousand_deep_chain_is_refused_without_recursion(
    trained: dict[str, Any],
) -> None:
    depth = 100_000
    left, right = [], []
    for i in range(depth):  # node 2i splits into a leaf 2i+1 and the next split 2i+2
        left += [2 * i + 1, -1]
        right += [2 * i + 2, -1]
    left.append(-1)
    right.append(-1)
    lib = _with_tree(trained, left, right)
    with pytest.raises(LibraryError) as info:
        check_library(json.loads(dumps(lib)))
    assert info.value.diagnostics[0].message.endswith(
        f"the tree is deeper than {MAX_TREE_DEPTH} levels"
    )


def test_a_node_no_path_reaches_is_refused(trained: dict[str, Any]) -> None:
    lib = _with_tree(trained, [1, -1, -1], [2, -1, -1])
    check_library(json.loads(dumps(lib)))  # a proper tree loads
    lib = _with_tree(trained, [1, -1, -1, -1], [2, -1, -1, -1])
    with pytest.raises(LibraryError) as info:
        check_library(json.loads(dumps(lib)))
    assert info.value.diagnostics[0].message.endswith("tree node 3 is not reached from the root")


# ---- numbers -----------------------------------------------------------------------------------
TRAIN = ["train", str(COLUMN), "--demos", str(ALIGN_FRONT), "-o", "out.json"]
RUN = ["run", str(COLUMN), "-b", "Column", "-q"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([*TRAIN, "--seed", "-1"], "-1 is not in the range 0<=x<=4294967295"),
        ([*TRAIN, "--seed", "4294967296"], "4294967296 is not in the range 0<=x<=4294967295"),
        ([*TRAIN, "--max-depth", "9" * 20], "is not in the range 1<=x<=1000"),
        ([*TRAIN, "--min-samples-leaf", "9" * 20], "is not in the range 1<=x<=1000000000"),
        ([*TRAIN, "--k", "0"], "0 is not in the range 1<=x<=1000000"),
        (
            ["score", str(COLUMN), "--demos", str(ALIGN_FRONT), "--min-accuracy", "nan"],
            "'nan' is not a finite number",
        ),
        ([*RUN, "--steps", "1000000000000"], "1,000,000,000,000 ticks is more than the maximum"),
        ([*RUN, "--seed", "-5"], "-5 is not in the range 0<=x<=4294967295"),
        ([*RUN, "--teams", "0"], "0 is not in the range 1<=x<=1000000"),
        ([*RUN, "--area-per-agent", "nan"], "'nan' is not a finite number"),
        (
            [*RUN, "--agents", "Mid=1e25"],
            "--agents Mid=1e25: 1.0e+25 agents is more than the maximum of 1,000,000 "
            "(about 1.0e+19 GB needed); set HITABC_MAX_AGENTS to raise it",
        ),
        (
            [*RUN, "--agents", "Mid=600000", "--teams", "2"],
            "--teams 2: 1,200,000 agents is more than the maximum of 1,000,000",
        ),
        (["eval", str(COLUMN), "--mids", "2000000", "-q"], "2,000,000 agents is more than"),
    ],
    ids=lambda v: v if isinstance(v, str) else " ".join(v[-2:]),
)
def test_a_number_outside_its_range_is_a_usage_error(
    args: list[str], message: str, tmp_path: Path
) -> None:
    os.chdir(tmp_path)
    result = invoke(*args)
    assert result.exit_code == 2, result.output
    assert message in " ".join(result.output.split())
    assert not (tmp_path / "out.json").exists()


def test_the_maxima_are_raised_by_their_variables(tmp_path: Path) -> None:
    result = invoke(*RUN, "--steps", "20", env={"HITABC_MAX_STEPS": "10"})
    assert result.exit_code == 2 and "20 ticks is more than the maximum of 10" in result.output
    result = invoke(*RUN, "--agents", "Mid=20", "--steps", "2", env={"HITABC_MAX_AGENTS": "10"})
    assert result.exit_code == 2 and "20 agents is more than the maximum of 10" in result.output


def _four_gigabytes() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (4 * 1024**3, 4 * 1024**3))


def test_a_run_too_large_is_refused_under_an_address_space_limit() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "hitabc.cli", *RUN, "--agents", "Mid=1e25"],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=_four_gigabytes,
    )
    assert out.returncode == 2
    assert "about 1.0e+19 GB needed" in out.stderr and "Traceback" not in out.stderr


# ---- polish: modes, -o -, --json, colour, encodings ----------------------------------------------
def test_outputs_get_the_mode_of_a_plain_open(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        lib = tmp_path / "lib.json"
        assert run_cli("compile", str(COLUMN), "-o", str(lib)).exit_code == 0
        assert lib.stat().st_mode & 0o777 == 0o644
        lib.chmod(0o640)  # a replaced file keeps its mode, as with open()
        assert run_cli("compile", str(COLUMN), "-o", str(lib)).exit_code == 0
        assert lib.stat().st_mode & 0o777 == 0o640
        os.umask(0o077)
        other = tmp_path / "other.json"
        assert run_cli("compile", str(COLUMN), "-o", str(other)).exit_code == 0
        assert other.stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(old)


def test_compile_to_stdout_writes_no_file_named_dash(tmp_path: Path) -> None:
    os.chdir(tmp_path)
    result = run_cli("compile", str(COLUMN), "-o", "-")
    assert result.exit_code == 0
    assert json.loads(result.stdout)["format"] == "hitabc-library"
    assert result.stderr.startswith("-: 16 behaviors, 14 instances")
    assert not (tmp_path / "-").exists()


def test_train_and_demonstrate_to_stdout(tmp_path: Path) -> None:
    os.chdir(tmp_path)
    result = run_cli("train", str(COLUMN), "--demos", str(ALIGN_FRONT), "-o", "-")
    assert result.exit_code == 0
    assert json.loads(result.stdout)["kind"] == "trained"
    result = run_cli(
        *["demonstrate", str(TRAINER_COLUMN), "-b", "AlignFront", "-e", "Column"],
        *["--episodes", "1", "--rounds", "1", "--steps", "100", "-o", "-"],
    )
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("behavior,episode,step,agent,state,next_state,kind,")
    assert not (tmp_path / "-").exists()


@pytest.mark.parametrize(
    ("args", "keys"),
    [
        (["validate", str(COLUMN)], {"diagnostics", "errors", "warnings"}),
        (["compile", str(COLUMN), "-o", "lib.json"], {"output", "behaviors", "instances"}),
        (
            ["train", str(COLUMN), "--demos", str(ALIGN_FRONT), "-o", "t.json"],
            {"output", "learner", "samples", "untrained", "skipped"},
        ),
        (["run", str(COLUMN), "-b", "Column", "--steps", "5"], {"behavior", "done", "steps"}),
        (["score", str(COLUMN), "--demos", str(ALIGN_FRONT)], {"accuracy"}),
        (["run", str(COLUMN), "-b", "Colum"], {"diagnostics", "errors"}),
    ],
    ids=lambda v: v[0] if isinstance(v, list) else "",
)
def test_one_json_flag_on_every_command_that_reports(
    args: list[str], keys: set[str], tmp_path: Path
) -> None:
    os.chdir(tmp_path)
    result = invoke(*args, "--json")
    assert keys <= set(json.loads(result.stdout)), result.stdout


def test_the_old_format_option_of_validate_still_works() -> None:
    result = invoke("validate", str(COLUMN), "--format", "json")
    assert json.loads(result.stdout)["errors"] == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["run", str(COLUMN), "-b", "Colum", "-q"],
            "unknown entry 'Colum' (did you mean 'Column'?)",
        ),
        (["explain", "LIB", "-b", "FormCl"], "unknown behavior 'FormCl' (did you mean 'FormCol'?)"),
        (["render", str(COLUMN), "-b", "FormCl"], "unknown behavior 'FormCl' (did you mean"),
        (["tree", str(COLUMN), "-b", "FormCl"], "unknown behavior 'FormCl' (did you mean"),
    ],
    ids=lambda v: v[0] if isinstance(v, list) else "",
)
def test_one_wording_for_unknown_behaviors(args: list[str], message: str, tmp_path: Path) -> None:
    lib = tmp_path / "lib.json"
    run_cli("compile", str(COLUMN), "-o", str(lib))
    result = run_cli(*[str(lib) if a == "LIB" else a for a in args])
    assert result.exit_code == 1 and message in result.stderr


def test_colour_on_request_and_never_with_no_color(tmp_path: Path) -> None:
    bad = tmp_path / "bad.hitab"
    bad.write_text("hitab 1\nagent {\n")
    always = invoke("--color", "always", "validate", str(bad))
    assert "\x1b[31m\x1b[1merror[E001]:\x1b[0m" in always.output
    assert "\x1b[" not in invoke("--color", "never", "validate", str(bad)).output
    # auto: not a terminal here, and NO_COLOR set
    assert "\x1b[" not in invoke("validate", str(bad), env={"NO_COLOR": "1"}).output


def test_tree_survives_an_output_encoding_without_box_drawing() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "hitabc.cli", "tree", str(COLUMN), "-b", "Column"],
        capture_output=True,
        timeout=120,
        env={**os.environ, "PYTHONIOENCODING": "cp1252"},
    )
    assert out.returncode == 0, out.stderr
    text = out.stdout.decode("cp1252")
    assert "|-- " in text and "`-- " in text and "Traceback" not in out.stderr.decode()


# ---- examples, demonstrate, train --skip-unknown -------------------------------------------------
def test_examples_are_copied_out(tmp_path: Path) -> None:
    target = tmp_path / "ex"
    result = run_cli("examples", str(target))
    shipped = sorted(
        p.relative_to(ROOT / "specs").as_posix()
        for p in (ROOT / "specs").rglob("*")
        if p.suffix in (".hitab", ".csv", ".json")
    )
    assert result.stdout.startswith(f"{len(shipped)} example files in {target}/")
    assert sorted(p.relative_to(target).as_posix() for p in target.rglob("*") if p.is_file()) == (
        shipped
    )
    again = run_cli("examples", str(target))
    assert again.exit_code == 1 and "exists; nothing was copied" in again.stderr
    assert run_cli("examples", str(target), "--force").exit_code == 0
    assert run_cli("validate", str(target / "formations" / "column.hitab")).exit_code == 0


def test_demonstrate_checks_its_output_before_recording(tmp_path: Path) -> None:
    result = run_cli(
        *["demonstrate", str(TRAINER_COLUMN), "-b", "AlignFront", "-e", "Column"],
        *["-o", str(tmp_path / "missing" / "out.csv")],
    )
    assert result.exit_code == 1
    assert "error[E006]: cannot write" in result.stderr and "round" not in result.stderr


def test_train_reports_every_unknown_behavior_and_skips_them_on_request(tmp_path: Path) -> None:
    out = tmp_path / "t.json"
    result = run_cli("train", str(COLUMN), "--demos", str(DEMOS), "-o", str(out))
    unknown = [line for line in result.stderr.splitlines() if "error[E062]" in line]
    assert result.exit_code == 1 and len(unknown) == 6 and not out.exists()
    result = run_cli("train", str(COLUMN), "--demos", str(DEMOS), "-o", str(out), "--skip-unknown")
    assert result.exit_code == 0, result.stderr
    assert "warning: left out 6 file(s) of behaviors the spec lacks: " in result.stderr
    assert "FormRow (" in result.stderr and out.exists()


# ---- bounded output, learning curves -----------------------------------------------------------
def test_text_output_stops_after_a_hundred_diagnostics_with_a_count(tmp_path: Path) -> None:
    rules = "\n".join(f"        Go -> Nowhere{i}" for i in range(250))
    spec = tmp_path / "bad.hitab"
    spec.write_text(
        "hitab 1\nagent Robot {\n    atomic Forward\n}\nbehavior Bad for Robot {\n"
        f"    states Go = Forward, Done\n    transitions {{\n        Start -> Go\n{rules}\n"
        "    }\n}\n"
    )
    result = invoke("validate", str(spec))
    headlines = [
        line for line in result.output.splitlines() if re.search(r"(error|warning)\[", line)
    ]
    assert len(headlines) == 100  # 99 errors and the warning that Done is never reached
    assert "... and 151 more (151 error(s), 0 warning(s)) not shown; set " in result.output
    assert result.output.endswith("250 error(s), 1 warning(s)\n")
    everything = invoke("validate", str(spec), env={"HITABC_MAX_DIAGNOSTICS": "0"})
    assert everything.output.count("error[E026]") == 250
    assert len(json.loads(invoke("validate", str(spec), "--json").stdout)["diagnostics"]) == 251


@pytest.mark.parametrize("suffix", ["png", "svg"])
def test_score_plots_a_learning_curve(suffix: str, tmp_path: Path) -> None:
    lib = tmp_path / "trained.json"
    assert run_cli("train", str(COLUMN), "--demos", str(ALIGN_FRONT), "-o", str(lib)).exit_code == 0
    heldout = ROOT / "specs" / "formations" / "heldout" / "AlignFront.csv"
    plot = tmp_path / f"curve.{suffix}"
    result = run_cli("score", str(lib), "--demos", str(heldout), "--plot", str(plot))
    assert result.exit_code == 0, result.output
    assert f"{plot}: learning curve of 11 points, up to " in result.stderr
    start = plot.read_bytes()[:200]
    assert start.startswith(b"\x89PNG") if suffix == "png" else b"<svg" in start


def test_a_learning_curve_needs_a_plot_format_and_demonstrations(tmp_path: Path) -> None:
    heldout = ROOT / "specs" / "formations" / "heldout" / "AlignFront.csv"
    result = run_cli("score", str(COLUMN), "--demos", str(heldout), "--plot", "c.svg")
    assert result.exit_code == 1 and "names no demonstrations it was trained on" in result.stderr
    result = run_cli(
        *["score", str(COLUMN), "--demos", str(heldout), "--plot", str(tmp_path / "c.jpg")],
        *["--train-demos", str(ALIGN_FRONT)],
    )
    assert result.exit_code == 1 and "is written as png or svg" in result.stderr
