"""Every command fails politely: a missing file, a directory where a file belongs, an output
that cannot be written and a bad option value each give one message and the exit code of one
table (docs/cli.md), and never a Python traceback:

    0 success, 1 bad input (our diagnostics), 2 usage error (click), 3 internal error,
    130 interrupted.

Most cases run `hitabc.cli.main` in-process (the console script's own entry point, so click's
errors map to 2 exactly as installed); a few run the installed `hitabc` in a subprocess, and
docs/cli.md's examples are run as written."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import ROOT, run_cli

from hitabc.cli import app as cli_module

HITABC = Path(sys.executable).parent / "hitabc"
SPECS = ROOT / "specs" / "formations"
COLUMN = SPECS / "column.hitab"
TRAINER = SPECS / "trainer" / "column.hitab"
OK, ERRORS, USAGE, INTERNAL, INTERRUPTED = 0, 1, 2, 3, 130

Hitabc = Callable[..., tuple[int, str]]


@pytest.fixture
def hitabc(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> Hitabc:
    """Run `hitabc ARGS` through main() in tmp_path: (exit code, stdout and stderr)."""
    monkeypatch.chdir(tmp_path)

    def run(*args: str) -> tuple[int, str]:
        monkeypatch.setattr(sys, "argv", ["hitabc", *args])
        capsys.readouterr()
        with pytest.raises(SystemExit) as info:
            cli_module.main()
        out = capsys.readouterr()
        code = info.value.code
        return (code if isinstance(code, int) else ERRORS if code else OK), out.out + out.err

    return run


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Inputs the cases name: a compiled library, a demonstration, a directory, a file."""
    root = tmp_path_factory.mktemp("inputs")
    lib, demo = root / "column.json", root / "AlignFront.csv"
    assert run_cli("compile", str(COLUMN), "-o", str(lib)).exit_code == 0
    assert (
        run_cli(
            "demonstrate",
            str(TRAINER),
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
            str(demo),
        ).exit_code
        == 0
    )
    (root / "adir").mkdir()
    return {
        "LIB": str(lib),
        "DEMO": str(demo),
        "DIR": str(root / "adir"),
        "SPEC": str(COLUMN),
        "TRAINER": str(TRAINER),
        "FILE": str(lib),
        "MISSING": str(root / "missing.hitab"),
        "MISSINGJSON": str(root / "missing.json"),
        "NOWHERE": str(root / "nowhere" / "out.json"),
    }


# (command line, exit code, text the output must contain); capitals name `files`.
CASES: dict[str, tuple[str, int, str]] = {
    # validate
    "validate-ok": ("validate SPEC", OK, ": ok"),
    "validate-missing": ("validate MISSING", ERRORS, "no such file"),
    "validate-dir": ("validate DIR", ERRORS, "is a directory"),
    "validate-bad-format": ("validate SPEC --format yaml", USAGE, "Invalid value for '--format'"),
    # compile
    "compile-ok": ("compile SPEC -o out.json", OK, "behaviors"),
    "compile-missing": ("compile MISSING -o out.json", ERRORS, "no such file"),
    "compile-dir": ("compile DIR -o out.json", ERRORS, "is a directory"),
    "compile-out-nowhere": ("compile SPEC -o NOWHERE", ERRORS, "cannot write"),
    "compile-out-dir": ("compile SPEC -o DIR", ERRORS, "is a directory"),
    "compile-no-output": ("compile SPEC", USAGE, "Missing option '-o'"),
    "compile-unknown-entry": ("compile SPEC --entry Nope -o out.json", ERRORS, "E043"),
    # render
    "render-ok": ("render LIB --behavior FormCol", OK, "digraph"),
    "render-missing": ("render MISSINGJSON --behavior FormCol", ERRORS, "no such file"),
    "render-dir": ("render DIR --behavior FormCol", ERRORS, "is a directory"),
    "render-out-nowhere": ("render LIB --behavior FormCol -o NOWHERE", ERRORS, "cannot write"),
    "render-out-dir": ("render LIB --behavior FormCol -o DIR", ERRORS, "is a directory"),
    "render-bad-format": ("render LIB --behavior FormCol --format gif", USAGE, "'gif'"),
    "render-nothing-named": ("render LIB", USAGE, "--behavior"),
    "render-unknown-behavior": ("render LIB --behavior Nope", ERRORS, "Nope"),
    # tree
    "tree-ok": ("tree LIB", OK, "Column"),
    "tree-missing": ("tree MISSINGJSON", ERRORS, "no such file"),
    "tree-dir": ("tree DIR", ERRORS, "is a directory"),
    "tree-unknown-behavior": ("tree LIB --behavior Nope", ERRORS, "Nope"),
    # train
    "train-ok": ("train LIB --demos DEMO -o out.json", OK, "trained by tree"),
    "train-missing": ("train MISSINGJSON --demos DEMO -o out.json", ERRORS, "no such file"),
    "train-dir": ("train DIR --demos DEMO -o out.json", ERRORS, "is a directory"),
    "train-missing-demos": ("train LIB --demos MISSING -o out.json", ERRORS, "no such file"),
    "train-empty-demo-dir": ("train LIB --demos DIR -o out.json", ERRORS, "E060"),
    "train-out-nowhere": ("train LIB --demos DEMO -o NOWHERE", ERRORS, "cannot write"),
    "train-out-dir": ("train LIB --demos DEMO -o DIR", ERRORS, "is a directory"),
    "train-bad-learner": ("train LIB --demos DEMO -o out.json --learner foo", USAGE, "'foo'"),
    "train-zero-k": ("train LIB --demos DEMO -o out.json --k 0", USAGE, "--k"),
    "train-zero-depth": ("train LIB --demos DEMO -o out.json --max-depth 0", USAGE, "--max-depth"),
    "train-bad-seed": ("train LIB --demos DEMO -o out.json --seed x", USAGE, "--seed"),
    # explain
    "explain-ok": ("explain LIB --behavior GotoAvoid", OK, "behavior GotoAvoid"),
    "explain-missing": ("explain MISSINGJSON", ERRORS, "no such file"),
    "explain-dir": ("explain DIR", ERRORS, "is a directory"),
    "explain-not-a-library": ("explain DEMO", ERRORS, "not valid JSON"),
    "explain-unknown-behavior": ("explain LIB --behavior Nope", ERRORS, "E043"),
    # run
    "run-ok": ("run TRAINER -b Column --agents Mid=2 --steps 5 -q", OK, "after 5 ticks"),
    "run-missing": ("run MISSINGJSON -b Column", ERRORS, "no such file"),
    "run-dir": ("run DIR -b Column", ERRORS, "is a directory"),
    "run-trace-nowhere": ("run LIB -b Column --steps 5 -q --trace NOWHERE", ERRORS, "cannot write"),
    "run-trace-dir": ("run LIB -b Column --steps 5 -q --trace DIR", ERRORS, "is a directory"),
    "run-plot-nowhere": ("run LIB -b Column --steps 5 -q --plot NOWHERE", ERRORS, "cannot write"),
    "run-plot-dir": ("run LIB -b Column --steps 5 -q --plot DIR", ERRORS, "is a directory"),
    "run-gif-nowhere": ("run LIB -b Column --steps 5 -q --gif NOWHERE", ERRORS, "cannot write"),
    "run-gif-dir": ("run LIB -b Column --steps 5 -q --gif DIR", ERRORS, "is a directory"),
    "run-zero-steps": ("run LIB -b Column --steps 0", USAGE, "--steps"),
    "run-negative-steps": ("run LIB -b Column --steps -5", USAGE, "--steps"),
    "run-zero-teams": ("run LIB -b Column --teams 0", USAGE, "--teams"),
    "run-zero-trace-every": ("run LIB -b Column --trace-every 0", USAGE, "--trace-every"),
    "run-bad-agents": ("run LIB -b Column --agents Mid=abc", USAGE, "'abc' is not a whole"),
    "run-negative-agents": ("run LIB -b Column --agents Mid=-1", USAGE, "negative"),
    "run-unknown-group": (
        "run LIB -b Column --agents Foo=1 --steps 5",
        ERRORS,
        "'Foo' is not a group",
    ),
    "run-unknown-behavior": ("run LIB -b Nope --steps 5 -q", ERRORS, "unknown entry 'Nope'"),
    "run-no-behavior": ("run LIB", USAGE, "Missing option '--behavior'"),
    "run-unknown-primitives": (
        "run LIB -b Column --primitives no_such_module_xyz",
        ERRORS,
        "cannot load primitives module",
    ),
    # demonstrate
    "demonstrate-ok": (
        "demonstrate TRAINER -b AlignFront -e Column --episodes 1 --rounds 1 "
        "--steps 50 -o demo.csv",
        OK,
        "samples",
    ),
    "demonstrate-missing": (
        "demonstrate MISSING -b AlignFront -e Column -o demo.csv",
        ERRORS,
        "no such file",
    ),
    "demonstrate-dir": (
        "demonstrate DIR -b AlignFront -e Column -o demo.csv",
        ERRORS,
        "is a directory",
    ),
    "demonstrate-out-nowhere": (
        "demonstrate TRAINER -b AlignFront -e Column --episodes 1 --rounds 1 --steps 20 -o NOWHERE",
        ERRORS,
        "cannot write",
    ),
    "demonstrate-out-dir": (
        "demonstrate TRAINER -b AlignFront -e Column --episodes 1 --rounds 1 --steps 20 -o DIR",
        ERRORS,
        "is a directory",
    ),
    "demonstrate-zero-steps": (
        "demonstrate TRAINER -b AlignFront -e Column --steps 0 -o demo.csv",
        USAGE,
        "--steps",
    ),
    "demonstrate-negative-rounds": (
        "demonstrate TRAINER -b AlignFront -e Column --rounds -1 -o demo.csv",
        USAGE,
        "--rounds",
    ),
    "demonstrate-zero-episodes": (
        "demonstrate TRAINER -b AlignFront -e Column --episodes 0 -o demo.csv",
        USAGE,
        "--episodes",
    ),
    "demonstrate-bad-agents": (
        "demonstrate TRAINER -b AlignFront -e Column --agents Mid=abc -o demo.csv",
        USAGE,
        "'abc' is not a whole",
    ),
    "demonstrate-unknown-behavior": (
        "demonstrate TRAINER -b Nope -e Column --episodes 1 --rounds 1 --steps 20 -o demo.csv",
        ERRORS,
        "Nope",
    ),
    # eval
    "eval-ok": (
        "eval TRAINER --formation column --mids 1 --seeds 1 --steps 40 -q -o ev",
        OK,
        "1 runs",
    ),
    "eval-missing": ("eval MISSINGJSON -q -o ev", ERRORS, "no such file"),
    "eval-dir": ("eval DIR -q -o ev", ERRORS, "is a directory"),
    "eval-out-is-a-file": (
        "eval LIB --formation column --mids 1 --seeds 1 -q -o FILE",
        ERRORS,
        "cannot create the output folder",
    ),
    "eval-unknown-formation": (
        "eval LIB --formation nope -o ev",
        ERRORS,
        "no scenario 'nope'",
    ),
    "eval-unknown-scenario": (
        "eval LIB --scenario Colum -o ev",
        ERRORS,
        "did you mean 'Column'",
    ),
    "eval-negative-hold": ("eval LIB --hold -1 -o ev", USAGE, "--hold"),
    "eval-bad-mids": ("eval LIB --mids x -o ev", USAGE, "--mids"),
    "eval-negative-mids": ("eval LIB --mids -1 -o ev", USAGE, "--mids"),
    "eval-zero-seeds": ("eval LIB --seeds 0 -o ev", USAGE, "--seeds"),
    "eval-zero-steps": ("eval LIB --steps 0 -o ev", USAGE, "--steps"),
    "eval-zero-jobs": ("eval LIB --jobs 0 -o ev", USAGE, "--jobs"),
    # score
    "score-ok": ("score LIB --demos DEMO", OK, "samples reproduced"),
    "score-missing": ("score MISSINGJSON --demos DEMO", ERRORS, "no such file"),
    "score-dir": ("score DIR --demos DEMO", ERRORS, "is a directory"),
    "score-missing-demos": ("score LIB --demos MISSING", ERRORS, "no such file"),
    "score-empty-demo-dir": ("score LIB --demos DIR", ERRORS, "E060"),
    "score-below-threshold": (
        "score LIB --demos DEMO --min-accuracy 1",
        ERRORS,
        "below --min-accuracy",
    ),
    "score-bad-threshold": ("score LIB --demos DEMO --min-accuracy 2", USAGE, "--min-accuracy"),
    "score-no-demos": ("score LIB", USAGE, "Missing option '--demos'"),
    # the group itself
    "help": ("--help", OK, "Commands:"),
    "version": ("--version", OK, "hitabc, version"),
    "unknown-command": ("frobnicate", USAGE, "No such command"),
    "unknown-option": ("validate SPEC --frob", USAGE, "No such option"),
}
COMMANDS = (
    "validate",
    "compile",
    "render",
    "tree",
    "train",
    "explain",
    "run",
    "demonstrate",
    "eval",
    "score",
)


def test_every_command_has_its_failure_cases() -> None:
    for command in COMMANDS:
        kinds = {case.split("-", 1)[1] for case in CASES if case.startswith(command + "-")}
        assert {"ok", "missing", "dir"} <= kinds, command
    for command in ("compile", "render", "train", "run", "demonstrate"):  # they write files
        mine = [c for c in CASES if c.startswith(command + "-")]
        assert any(c.endswith("-nowhere") for c in mine), command
        assert any(c.endswith("-dir") and c != f"{command}-dir" for c in mine), command


@pytest.mark.parametrize("case", sorted(CASES))
def test_exit_code_and_message(case: str, hitabc: Hitabc, files: dict[str, str]) -> None:
    line, code, text = CASES[case]
    args = [files.get(word, word) for word in line.split()]
    got, output = hitabc(*args)
    assert "Traceback" not in output
    assert (got, text in output) == (code, True), output
    if code == ERRORS:
        assert re.search(r"error(\[E\d{3}\])?:", output), output
    if code == USAGE:
        assert "Usage:" in output or "Error:" in output


def test_an_internal_error_is_exit_3_without_a_traceback_unless_debug(
    hitabc: Hitabc, monkeypatch: pytest.MonkeyPatch
) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("a bug of ours")

    monkeypatch.setattr("hitabc.model.check.check", boom)  # imported when validate runs
    code, output = hitabc("validate", str(COLUMN))
    assert code == INTERNAL and "internal error: RuntimeError: a bug of ours" in output
    assert "Traceback" not in output and "--debug" in output
    code, output = hitabc("--debug", "validate", str(COLUMN))
    assert code == INTERNAL and "Traceback" in output


def test_an_interrupt_inside_a_command_is_exit_130(
    hitabc: Hitabc, monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr("hitabc.model.check.check", interrupted)
    code, output = hitabc("validate", str(COLUMN))
    assert code == INTERRUPTED and "interrupted" in output and "Traceback" not in output


# ---- the installed console script ------------------------------------------------------------
def _installed(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(HITABC), *args], capture_output=True, text=True, cwd=cwd, timeout=120
    )


@pytest.mark.parametrize(
    "args,code",
    [
        (["validate", str(COLUMN)], OK),
        (["validate", "missing.hitab"], ERRORS),
        (["compile", str(COLUMN), "-o", "nowhere/lib.json"], ERRORS),
        (["run", str(COLUMN), "-b", "Column", "--steps", "0"], USAGE),
        (["run", str(COLUMN), "-b", "Column", "--agents", "Mid=abc"], USAGE),
        (["train", str(COLUMN), "--demos", ".", "-o", "x.json", "--learner", "foo"], USAGE),
        (["eval", str(COLUMN), "--formation", "nope"], ERRORS),
        (["nosuchcommand"], USAGE),
    ],
    ids=[
        "ok",
        "missing",
        "unwritable",
        "zero-steps",
        "bad-agents",
        "bad-learner",
        "bad-formation",
        "unknown-command",
    ],
)
def test_the_installed_command_exits_by_the_table(
    args: list[str], code: int, tmp_path: Path
) -> None:
    done = _installed(*args, cwd=tmp_path)
    assert done.returncode == code, done.stdout + done.stderr
    assert "Traceback" not in done.stdout + done.stderr


def _default_sigint() -> None:
    """In the run's process, before it starts: SIGINT neither ignored nor blocked, as a
    terminal's Ctrl-C finds a command. A suite started in the background by a shell
    inherits SIGINT ignored, and a process forked while SIGINT is blocked (loky blocks it
    while it starts its resource tracker) starts with it blocked; the run would keep
    either and never see the Ctrl-C."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_during_a_run_is_exit_130_and_leaves_no_output(tmp_path: Path) -> None:
    trace = tmp_path / "trace.csv"
    trace.write_text("previous\n")
    proc = subprocess.Popen(
        [
            str(HITABC),
            "run",
            str(TRAINER),
            "-b",
            "Column",
            "--agents",
            "Mid=40",
            "--steps",
            "200000",
            "--no-until-done",
            "--trace",
            str(trace),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        preexec_fn=_default_sigint,
    )
    deadline = time.monotonic() + 60
    seen = ""
    # The run is under way once its trace's temporary file has rows (no progress bar: stderr
    # is not a terminal).
    while time.monotonic() < deadline and not any(
        p.name.startswith(".trace.csv.") and p.stat().st_size > 0 for p in tmp_path.iterdir()
    ):
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == INTERRUPTED, seen + err
    assert "interrupted" in err and "Traceback" not in out + seen + err
    assert trace.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace.csv"]


def test_a_reader_that_goes_away_stops_the_command_quietly(tmp_path: Path) -> None:
    """`hitabc ... | head`: once stdout's reader is gone, the command stops with 141 (128 +
    SIGPIPE, as a shell reports it) and prints nothing more, no traceback."""
    proc = subprocess.Popen(
        [str(HITABC), "tree", str(COLUMN)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the command has started writing
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == cli_module.EXIT_BROKEN_PIPE, err
    assert err == ""


# ---- docs/cli.md ---------------------------------------------------------------------------
def _doc_examples() -> list[str]:
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```console\n(.*?)```", text, re.S)
    return [
        line[2:] for block in blocks for line in block.splitlines() if line.startswith("$ hitabc ")
    ]


def test_the_exit_code_table_in_the_docs_is_the_one_in_the_code() -> None:
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    rows = dict(re.findall(r"^\| (\d+) \| ([^|]+?) \|", text, re.M))
    assert {int(k) for k in rows} == {
        OK,
        ERRORS,
        USAGE,
        INTERNAL,
        INTERRUPTED,
        cli_module.EXIT_BROKEN_PIPE,
    }
    assert (
        cli_module.EXIT_OK,
        cli_module.EXIT_ERRORS,
        cli_module.EXIT_USAGE,
        cli_module.EXIT_INTERNAL,
    ) == (OK, ERRORS, USAGE, INTERNAL)


def test_every_command_is_documented_with_an_example() -> None:
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    examples = _doc_examples()
    for command in COMMANDS:
        assert f"## hitabc {command}" in text, command
        assert any(e.split()[1] == command for e in examples), command
        help_text = run_cli(command, "--help").output
        for option in re.findall(r"^\s+(?:-\w, )?(--[a-z][a-z-]*)", help_text, re.M):
            if option != "--help":
                assert f"`{option}" in text, f"{command} {option} is not in docs/cli.md"


def test_the_documented_examples_run(hitabc: Hitabc, tmp_path: Path) -> None:
    """As written, in order, from a folder with the repository's specs (outputs in out/)."""
    os.symlink(ROOT / "specs", tmp_path / "specs")
    (tmp_path / "out").mkdir()
    examples = _doc_examples()
    assert len(examples) >= 9
    for example in examples:
        code, output = hitabc(*example.split()[1:])
        assert code == OK, f"{example}\n{output}"


def test_run_writes_an_animated_gif(hitabc: Hitabc, tmp_path: Path) -> None:
    from PIL import Image

    gif = tmp_path / "run.gif"
    code, output = hitabc(
        "run",
        str(TRAINER),
        "-b",
        "Column",
        "--agents",
        "Mid=2",
        "--steps",
        "400",
        "-q",
        "--gif",
        str(gif),
    )
    assert code == OK, output
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames > 10
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]  # no temporary left


@pytest.mark.parametrize("command", ["tree", "render", "explain"])
def test_every_behavior_option_has_the_short_form(command: str, tmp_path: Path) -> None:
    """-b is --behavior for every command that takes one, as for run and demonstrate."""
    source = str(COLUMN)
    if command == "explain":
        source = str(tmp_path / "column.json")
        assert run_cli("compile", str(COLUMN), "-o", source).exit_code == 0
    name = "AlignTailCol"
    outputs = []
    for flag in ("-b", "--behavior"):
        extra = ("-o", str(tmp_path / f"{flag}.dot")) if command == "render" else ()
        result = run_cli(command, source, flag, name, *extra)
        assert result.exit_code == 0, result.output
        outputs.append(
            result.output + ((tmp_path / f"{flag}.dot").read_text() if command == "render" else "")
        )
    assert outputs[0] == outputs[1] and name in outputs[0]


def test_render_to_dash_is_stdout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    dash = run_cli("render", str(COLUMN), "-b", "FormCol", "-o", "-")
    plain = run_cli("render", str(COLUMN), "-b", "FormCol")
    assert dash.exit_code == 0 and dash.output == plain.output
    assert dash.output.startswith('digraph "FormCol"')
    assert not (tmp_path / "-").exists()
