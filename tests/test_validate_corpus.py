"""The corpora and the shipped specs as a test suite: every file under tests/corpus/bad/ gives
exactly the diagnostics its leading `# expect:` lines name, every file under tests/corpus/good/
validates with no diagnostic at all, and the specs under specs/ validate clean."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from conftest import BAD, CORPUS, GOOD, SPECS, rel_id

from hitabc.core.codes import CODES
from hitabc.core.errors import Diagnostic
from hitabc.model.check import CheckResult, check

# `# expect: error[E012] at 5:13`, or `... at lib/other.hitab:3:5` for a diagnostic in an
# included file (relative to the bad corpus folder).
MARKER = re.compile(
    r"#\s*expect:\s*(?P<severity>error|warning)\[(?P<code>[EW]\d{3})\]\s+at\s+"
    r"(?:(?P<file>\S+):)?(?P<line>\d+):(?P<col>\d+)\s*$"
)

# Front-end codes that no committed file can show; test_validate.py builds their inputs.
GENERATED = {
    "E004": "file too large: an 8 MiB file is written by the test",
    "E006": "cannot read file: only a root file given on the command line can be unreadable",
    "E033": "includes nested too deeply: a chain of 34 files is written by the test",
}

Key = tuple[str, str, str, int, int]  # severity, code, resolved file, line, column


def expected(path: Path) -> set[Key]:
    """The markers of the leading comment block (bytes read as Latin-1: a file may be bad)."""
    out: set[Key] = set()
    for raw in path.read_bytes().split(b"\n"):
        line = raw.decode("latin-1").strip()
        if not line.startswith("#"):
            break
        m = MARKER.match(line)
        if m:
            where = (path.parent / m["file"]) if m["file"] else path
            out.add((m["severity"], m["code"], str(where.resolve()), int(m["line"]), int(m["col"])))
    return out


def actual(result: CheckResult) -> set[Key]:
    return {
        (d.severity.value, d.code, str(Path(d.span.file).resolve()), d.span.line, d.span.col)
        for d in result.diagnostics
    }


@pytest.mark.parametrize("path", BAD, ids=rel_id)
def test_bad_file_gives_exactly_its_markers(path: Path) -> None:
    want = expected(path)
    assert want, f"{path.name} has no '# expect:' line"
    got = actual(check([str(path)]))
    assert got == want, _explain(got, want)


def _explain(got: set[Key], want: set[Key]) -> str:
    def show(keys: set[Key]) -> str:
        return (
            ", ".join(
                f"{s}[{c}] at {Path(f).name}:{ln}:{col}"
                for s, c, f, ln, col in sorted(keys, key=lambda k: k[2:])
            )
            or "-"
        )

    return f"missing: {show(want - got)}; unexpected: {show(got - want)}"


# -- every message names the element it points at ------------------------------------------

_TOKEN = re.compile(r'"[^"\n]*"|[A-Za-z0-9_]+|\S')


def offending_token(d: Diagnostic, result: CheckResult) -> str | None:
    """The first token under the diagnostic's span, quotes stripped; None when no source."""
    text = result.sources.get(d.span.file)
    if text is None:
        return None
    lines = text.split("\n")
    src = lines[d.span.line - 1] if 0 < d.span.line <= len(lines) else ""
    m = _TOKEN.search(src, max(d.span.col - 1, 0))
    return m.group(0).strip('"') if m else ""


def _bad_byte(d: Diagnostic) -> str:
    # The corpus's non-UTF-8 file is ASCII before its bad byte, so columns are byte offsets.
    data = Path(d.span.file).read_bytes().split(b"\n")[d.span.line - 1]
    return f"0x{data[d.span.col - 1]:02x}"


@pytest.mark.parametrize("path", BAD, ids=rel_id)
def test_every_message_names_the_offending_element(path: Path) -> None:
    result = check([str(path)])
    for d in result.diagnostics:
        token = offending_token(d, result)
        if d.code == "E003":
            assert _bad_byte(d) in d.message
        elif not token:
            assert "end of file" in d.message, d.headline()
        else:
            assert token in d.message, f"{d.headline()} does not name {token!r}"


def test_bad_corpus_covers_every_front_end_code() -> None:
    front_end = {c for c in CODES if c.startswith("W") or int(c[1:]) < 40}
    marked = {k[1] for path in BAD for k in expected(path)}
    assert front_end - marked == set(GENERATED)
    assert marked <= set(CODES)


# -- good corpus and shipped specs ------------------------------------------------------------


@pytest.mark.parametrize("path", GOOD, ids=rel_id)
def test_good_file_has_no_diagnostics(path: Path) -> None:
    result = check([str(path)])
    assert [d.headline() for d in result.diagnostics] == []


def test_good_corpus_uses_every_construct() -> None:
    text = "\n".join(p.read_text("utf-8") for p in (CORPUS / "good").rglob("*.hitab"))
    constructs = [
        "use ",
        "agent ",
        "atomic ",
        "feature ",
        'marker "',
        "= self",
        "= associated",
        "closest(my group)",
        "closest(group 0)",
        "closest(group Wingmen)",
        "closest(parent)",
        "second_closest(parent)",
        "start ",
        "transitions {",
        " and ",
        " or ",
        "not ",
        " * ",
        " / ",
        " + ",
        " - ",
        "-DistanceTo",
        "true",
        "false",
        "e1",
        "<=",
        ">=",
        "==",
        "!=",
        "controller ",
        "joint ",
        "= (_,",
        "requires ",
        "group feature",
        "(all,",
        "(0,",
        "(Wingmen,",
        "Max,",
        "Min,",
        "Average,",
        "Range,",
        "Sum,",
        "X: Y",
        "Face = ",
        "transitions for ",
        "group 0 Front: Pair",
        "extends ",
        "closest(grandparent)",
        "for Watch, Picket",
        "on Watch, Picket",
        "(Guards: ",
        " on Picket",
    ]
    missing = [c for c in constructs if c not in text]
    assert not missing


def _included_by_others() -> set[Path]:
    inside: set[Path] = set()
    for spec in SPECS:
        loaded = {Path(f).resolve() for f in check([str(spec)]).sources}
        inside |= loaded - {spec.resolve()}
    return inside


def test_specs_exist() -> None:
    assert len(SPECS) >= 8


@pytest.mark.parametrize("path", SPECS, ids=rel_id)
def test_shipped_spec_has_no_errors_on_its_own(path: Path) -> None:
    result = check([str(path)])
    assert [d.headline() for d in result.errors] == []


def test_shipped_specs_are_clean_where_they_are_used() -> None:
    """An entry point (a spec no other spec includes) has no diagnostic at all; a library file
    checked on its own may only report unused declarations (W103): their users live in
    the files that include it."""
    libraries = _included_by_others()
    for spec in SPECS:
        diags = check([str(spec)]).diagnostics
        allowed = {"W103"} if spec.resolve() in libraries else set()
        assert [d.headline() for d in diags if d.code not in allowed] == []
    assert set(SPECS) - libraries, "no entry-point spec"
