"""`hitabc validate`: the text format (golden files), the JSON format, --werror, exit codes,
unreadable inputs, and no traceback whatever the input.

Golden files live in tests/golden/validate/; regenerate them with HITABC_UPDATE_GOLDEN=1 after
a deliberate change of the output, and read the diff before committing it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
from conftest import BAD, GOOD, ROOT, SPECS, rel_id, run_cli

from hitabc.core.codes import CODES

GOLDEN = ROOT / "tests" / "golden" / "validate"
GOLDEN_CASES = ["unknown_behavior", "wrong_arity", "lint_done_never", "syntax_unclosed_brace"]


@pytest.fixture(autouse=True)
def _from_root(monkeypatch: pytest.MonkeyPatch) -> None:
    # Paths in the output are as given on the command line: relative to the repository.
    monkeypatch.chdir(ROOT)


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


# -- text ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", GOLDEN_CASES)
def test_text_output_matches_golden(name: str) -> None:
    result = run_cli("validate", f"tests/corpus/bad/{name}.hitab")
    golden = GOLDEN / f"{name}.txt"
    if os.environ.get("HITABC_UPDATE_GOLDEN"):
        golden.parent.mkdir(parents=True, exist_ok=True)
        golden.write_text(result.stderr)
    assert result.stderr == golden.read_text()
    assert result.stdout == ""


def test_text_output_shape() -> None:
    result = run_cli("validate", "tests/corpus/bad/unknown_target.hitab")
    assert result.exit_code == 1
    assert result.stderr.split("\n") == [
        "tests/corpus/bad/unknown_target.hitab:6:25: error[E014]: unknown target or "
        "parameter 'Gaol' (did you mean 'Goal'?)",
        "   6 |     states   MoveToward(Gaol), Done",
        "     |                         ^~~~",
        "1 error(s), 0 warning(s)",
        "",
    ]


def test_clean_file_says_ok_on_stdout() -> None:
    result = run_cli("validate", rel(GOOD[0]), rel(GOOD[1]))
    assert result.exit_code == 0
    assert result.stdout == f"{rel(GOOD[0])}, {rel(GOOD[1])}: ok\n"
    assert result.stderr == ""


def test_several_files_are_one_program_and_every_diagnostic_is_reported(tmp_path: Path) -> None:
    a, b = tmp_path / "a.hitab", tmp_path / "b.hitab"
    a.write_text("hitab 1\nagent Robot { atomic Forwrd }\ntarget Goal = closest(group 0)\n")
    b.write_text("hitab 1\ntarget Goal = self\nagent Drone { feature Obstacl }\n")
    result = run_cli("validate", str(b), str(a))
    heads = [
        ln.replace(str(tmp_path), "")
        for ln in result.stderr.split("\n")
        if ": error[" in ln or ": warning[" in ln
    ]
    assert heads == [
        "/a.hitab:2:22: error[E025]: unknown primitive atomic behavior 'Forwrd' "
        "(did you mean 'Forward'?)",
        "/a.hitab:3:8: error[E016]: 'Goal' is already defined",  # b.hitab was read first
        "/b.hitab:2:8: warning[W103]: target 'Goal' is never used",
        "/b.hitab:3:23: error[E025]: unknown primitive feature 'Obstacl' "
        "(did you mean 'Obstacle'?)",
    ]
    assert result.stderr.endswith("3 error(s), 1 warning(s)\n")


# -- json ------------------------------------------------------------------------------------

SCHEMA = {
    "type": "object",
    "required": ["errors", "warnings", "diagnostics"],
    "additionalProperties": False,
    "properties": {
        "errors": {"type": "integer", "minimum": 0},
        "warnings": {"type": "integer", "minimum": 0},
        "diagnostics": {
            "type": "array",
            "items": {
                "type": "object",
                "additionalProperties": False,
                "required": [
                    "code",
                    "severity",
                    "message",
                    "file",
                    "line",
                    "column",
                    "end_line",
                    "end_column",
                    "hint",
                ],
                "properties": {
                    "code": {"enum": sorted(CODES)},
                    "severity": {"enum": ["error", "warning"]},
                    "message": {"type": "string", "minLength": 1},
                    "file": {"type": "string"},
                    "line": {"type": "integer", "minimum": 0},
                    "column": {"type": "integer", "minimum": 0},
                    "end_line": {"type": "integer", "minimum": 0},
                    "end_column": {"type": "integer", "minimum": 0},
                    "hint": {"type": "string"},
                },
            },
        },
    },
}


@pytest.mark.parametrize("path", [*BAD[:8], GOOD[0]], ids=rel_id)
def test_json_output_is_valid_and_alone_on_stdout(path: Path) -> None:
    result = run_cli("validate", "--format", "json", rel(path))
    report = json.loads(result.stdout)
    jsonschema.validate(report, SCHEMA)
    assert report["errors"] == sum(d["severity"] == "error" for d in report["diagnostics"])
    assert report["warnings"] == len(report["diagnostics"]) - report["errors"]
    assert result.exit_code == (1 if report["errors"] else 0)
    assert result.stderr == ""


def test_json_diagnostic_fields() -> None:
    result = run_cli("validate", "--format", "json", "tests/corpus/bad/unknown_aggregator.hitab")
    (d,) = json.loads(result.stdout)["diagnostics"]
    assert d == {
        "code": "E024",
        "severity": "error",
        "message": "unknown aggregator 'Maximum' (did you mean 'Max'?)",
        "file": "tests/corpus/bad/unknown_aggregator.hitab",
        "line": 6,
        "column": 43,
        "end_line": 6,
        "end_column": 50,
        "hint": "aggregators are Max, Min, Average, Range, Sum, Variation",
    }


def test_json_of_a_clean_file() -> None:
    result = run_cli("validate", "--format", "json", rel(SPECS[0]))
    assert json.loads(result.stdout) == {"errors": 0, "warnings": 0, "diagnostics": []}


# -- exit codes ------------------------------------------------------------------------------

WARNING_ONLY = "tests/corpus/bad/lint_unreachable.hitab"


def test_warnings_alone_exit_0() -> None:
    result = run_cli("validate", WARNING_ONLY)
    assert result.exit_code == 0
    assert "0 error(s), 1 warning(s)" in result.stderr


@pytest.mark.parametrize("fmt", ["text", "json"])
def test_werror_turns_warnings_into_failure(fmt: str) -> None:
    assert run_cli("validate", "--werror", "--format", fmt, WARNING_ONLY).exit_code == 1
    assert run_cli("validate", "--werror", "--format", fmt, rel(GOOD[0])).exit_code == 0


def test_errors_exit_1() -> None:
    assert run_cli("validate", "tests/corpus/bad/unknown_feature.hitab").exit_code == 1


def test_missing_file() -> None:
    result = run_cli("validate", "no/such/file.hitab")
    assert result.exit_code == 1
    assert result.stderr.startswith("no/such/file.hitab: error[E006]: no such file\n")


def test_directory_given_as_the_file() -> None:
    result = run_cli("validate", "specs")
    assert result.exit_code == 1
    assert "error[E006]: 'specs' is a directory" in result.stderr


def test_one_missing_file_among_good_ones_still_reports_the_rest(tmp_path: Path) -> None:
    bad = tmp_path / "bad.hitab"
    bad.write_text("hitab 1\ntarget T = closest(group Nobody)\n")
    result = run_cli("validate", "nope.hitab", str(bad))
    assert result.exit_code == 1
    assert "error[E006]" in result.stderr and "error[E019]" not in result.stderr


def hitabc(*args: str) -> subprocess.CompletedProcess[str]:
    """The installed entry point, hitabc.cli:main, as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "hitabc.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


@pytest.mark.parametrize(
    "args, code",
    [
        (["validate"], 2),
        (["validate", "--format", "xml", WARNING_ONLY], 2),
        (["validate", "--no-such-option", WARNING_ONLY], 2),
        (["validate", "specs/formations/formations.hitab"], 0),
        (["validate", "--werror", WARNING_ONLY], 1),
        (["validate", "no_such_file.hitab"], 1),
    ],
)
def test_exit_codes_of_the_entry_point(args: list[str], code: int) -> None:
    proc = hitabc(*args)
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr
    if code == 2:
        assert proc.stderr.startswith("Usage: ") or "Error:" in proc.stderr


# -- no traceback ----------------------------------------------------------------------------


@pytest.mark.parametrize("path", [*BAD, *GOOD, *SPECS], ids=rel_id)
def test_no_traceback_for_any_corpus_file(path: Path) -> None:
    for fmt in ("text", "json"):
        result = run_cli("validate", "--format", fmt, rel(path))
        assert result.exit_code in (0, 1)
        assert "Traceback" not in result.output and "internal error" not in result.output


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"\x00\x01\x02",
        b"\xff\xfe\x00h",
        b"hitab 1\n" * 3,
        b'hitab 1\nuse "/dev/null"',
        "hitab 1\n\u2028é".encode(),
    ],
)
def test_no_traceback_for_odd_bytes(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "odd.hitab"
    path.write_bytes(data)
    result = run_cli("validate", str(path))
    assert result.exit_code == 1
    assert "Traceback" not in result.output and "internal error" not in result.output
