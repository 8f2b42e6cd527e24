"""Parameter conflicts in joint behaviors, and binding errors, on the paper's own examples
(tests/corpus/conflicts/): each file gives exactly the errors its `# expect:` lines name,
compiled with the entries its `# entry:` lines name. For each conflict the hint's bound alias,
applied to the spec text, makes the spec compile clean: the suggested fix really fixes."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from conftest import CORPUS, rel_id, run_cli

from hitabc.compiler import compile_program
from hitabc.core.errors import CompileError, Diagnostic
from hitabc.model.check import check

CONFLICTS = CORPUS / "conflicts"
FILES = sorted(p for p in CONFLICTS.glob("*.hitab") if not p.name.startswith("_"))

MARKER = re.compile(r"#\s*expect:\s*error\[(?P<code>E\d{3})\]\s+at\s+(?P<line>\d+):(?P<col>\d+)")
ENTRY = re.compile(r"#\s*entry:\s*(?P<name>\w+)")


def header(path: Path) -> list[str]:
    lines = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        lines.append(line)
    return lines


def errors_of(path: Path) -> list[Diagnostic]:
    """Validation errors, or (when the spec is valid) compile errors."""
    result = check([str(path)])
    if result.errors:
        return result.errors
    entries = [m["name"] for line in header(path) if (m := ENTRY.match(line))]
    try:
        compile_program(result.program, entries or None)
    except CompileError as e:
        return e.diagnostics
    return []


@pytest.mark.parametrize("path", FILES, ids=rel_id)
def test_file_gives_exactly_its_expected_errors(path: Path) -> None:
    want = {
        (m["code"], int(m["line"]), int(m["col"]))
        for line in header(path)
        if (m := MARKER.match(line))
    }
    got = {(d.code, d.span.line, d.span.col) for d in errors_of(path)}
    assert got == want
    assert all(Path(d.span.file).resolve() == path.resolve() for d in errors_of(path))


# ---- the paper's three conflicts, message and hint word for word ---------------------------
PAPER = {
    "initht.hitab": (
        (13, 14, 13, 23),
        "parameter conflict in joint behavior 'InitHT': X is bound to 'Goal' here, shared "
        "with Head (AlignFront), but the Tail member 'GotoAvoid' (group 1) needs X = H",
        "behavior GotoAvoidForTail = GotoAvoid(X: H)",
        "resolve it with a bound alias: 'behavior GotoAvoidForTail = GotoAvoid(X: H)', use "
        "GotoAvoidForTail as the Tail member of InitHT, and drop the requirement 'Tail.X = H'",
    ),
    "movemids.hitab": (
        (13, 14, 13, 28),
        "parameter conflict in joint behavior 'MoveMids': X is bound to 'T' here, shared with "
        "Mid (MoveBetweenAvoid), but the Tail member 'MoveAwaySome' (group 1) needs X = CM",
        "behavior MoveAwaySomeForTail = MoveAwaySome(X: CM, Y: H)",
        "resolve it with a bound alias: 'behavior MoveAwaySomeForTail = MoveAwaySome(X: CM, "
        "Y: H)', use MoveAwaySomeForTail as the Tail member of MoveMids, and drop the "
        "requirements 'Tail.X = CM, Tail.Y = H'",
    ),
    "spreadmids.hitab": (
        (12, 14, 12, 30),
        "parameter conflict in joint behavior 'SpreadMids': X is bound to 'T' here, shared "
        "with Mid (SpreadBetween), but the Tail member 'MoveCloserTo' (group 1) needs X = CM",
        "behavior MoveCloserToForTail = MoveCloserTo(X: CM, Y: H)",
        "resolve it with a bound alias: 'behavior MoveCloserToForTail = MoveCloserTo(X: CM, "
        "Y: H)', use MoveCloserToForTail as the Tail member of SpreadMids, and drop the "
        "requirements 'Tail.X = CM, Tail.Y = H'",
    ),
}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_a_paper_conflict_is_reported_at_the_binding_state_with_its_alias(name: str) -> None:
    (line, col, end_line, end_col), message, alias, hint = PAPER[name]
    (d,) = errors_of(CONFLICTS / name)
    assert d.code == "E042"
    assert (d.span.line, d.span.col, d.span.end_line, d.span.end_col) == (
        line,
        col,
        end_line,
        end_col,
    )
    assert d.message == message
    assert d.hint == hint
    assert suggested_alias(d.hint) == alias


def test_the_non_conflict_alignlikehead_compiles_clean() -> None:
    assert errors_of(CONFLICTS / "alignlikehead.hitab") == []


# ---- applying the hint ------------------------------------------------------------------
def suggested_alias(hint: str) -> str:
    m = re.search(r"'(behavior \w+ = [^']+)'", hint)
    assert m, hint
    return m.group(1)


def _split_members(text: str) -> list[str]:
    """Top-level comma-separated members of a joint's `( ... )`."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch == "("
        depth -= ch == ")"
        if ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    return [*out, cur.strip()]


def apply_hint(text: str, hint: str, groups: list[str]) -> str:
    """Do what the hint says: add the alias, make it the group's member of the joint, drop the
    group's requirements."""
    alias_line = suggested_alias(hint)
    alias = alias_line.split()[1]
    group, joint = re.search(r"use \w+ as the (\w+) member of (\w+)", hint).groups()
    dropped = re.search(r"drop the requirements? '([^']+)'", hint).group(1).split(", ")
    # A joint declaration may continue on the next line with its `requires`.
    decl = re.search(rf"^joint {joint}\b.*?\)(\s*requires[^\n]*)?$", text, re.M | re.S)
    assert decl, joint
    head, _, rest = decl.group(0).partition("= (")
    members_text, _, requires = rest.rpartition(")")
    members = _split_members(members_text)
    members[groups.index(group)] = alias
    reqs = [r.strip() for r in requires.replace("requires", "", 1).split(",") if r.strip()]
    reqs = [r for r in reqs if r not in dropped]
    new = f"{head}= ({', '.join(members)})" + (f" requires {', '.join(reqs)}" if reqs else "")
    return text.replace(decl.group(0), new) + f"\n{alias_line}\n"


def compile_text(text: str, tmp_path: Path) -> list[Diagnostic]:
    shutil.copy(CONFLICTS / "_line.hitab", tmp_path / "_line.hitab")
    spec = tmp_path / "fixed.hitab"
    spec.write_text(text, encoding="utf-8")
    return errors_of(spec)


LINE_GROUPS = ["Head", "Tail", "Mid"]


@pytest.mark.parametrize("name", [*sorted(PAPER), "formcol.hitab"])
def test_applying_every_suggested_alias_makes_the_spec_compile_clean(
    name: str, tmp_path: Path
) -> None:
    text = (CONFLICTS / name).read_text(encoding="utf-8")
    first = errors_of(CONFLICTS / name)
    assert first and all(d.code == "E042" for d in first)
    for d in first:
        text = apply_hint(text, d.hint, LINE_GROUPS)
    assert compile_text(text, tmp_path) == []
    assert (
        run_cli(
            "compile", str(tmp_path / "fixed.hitab"), "-o", str(tmp_path / "fixed.json")
        ).exit_code
        == 0
    )


def test_the_fixed_initht_is_the_papers_gotohead(tmp_path: Path) -> None:
    """The paper's resolution: Tail goes to the Head, Head still faces the goal."""
    import json

    (d,) = errors_of(CONFLICTS / "initht.hitab")
    text = apply_hint((CONFLICTS / "initht.hitab").read_text(encoding="utf-8"), d.hint, LINE_GROUPS)
    assert "(AlignFront(X), GotoAvoidForTail, _)" in text
    assert "requires" not in text.split("joint InitHT", 1)[1].split("\n", 1)[0]
    assert compile_text(text, tmp_path) == []
    run_cli("compile", str(tmp_path / "fixed.hitab"), "-o", str(tmp_path / "f.json"))
    lib = json.loads((tmp_path / "f.json").read_text(encoding="utf-8"))
    names = {i["name"] for i in lib["instances"]}
    assert {"AlignFront(X=Goal)", "GotoAvoid(X=H)"} <= names


def test_a_conflict_prints_as_a_diagnostic_with_a_caret_and_the_hint(tmp_path: Path) -> None:
    result = run_cli("compile", str(CONFLICTS / "initht.hitab"), "-o", str(tmp_path / "x.json"))
    assert result.exit_code == 1
    assert result.stderr.splitlines()[:4] == [
        f"{CONFLICTS / 'initht.hitab'}:13:14: error[E042]: " + PAPER["initht.hitab"][1],
        "  13 |     states   InitHT(A), Done",
        "     |              ^~~~~~~~~",
        "     = hint: " + PAPER["initht.hitab"][3],
    ]
