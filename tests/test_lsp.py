"""The language server driven through its protocol: a child `python -m hitabc lsp` on pipes,
JSON-RPC requests and notifications as an editor sends them."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hitabc.editor.client import LspClient
from hitabc.model.check import check

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs" / "formations"
COLUMN = SPECS / "column.hitab"
LINE = SPECS / "line.hitab"
ROBOT = SPECS / "robot.hitab"
BEHAVIORS = SPECS / "behaviors.hitab"
TYPO = ("states   InitHT(A), AlignTailNeg(H), Done", "states   InitHT(A), AlignTailNge(H), Done")
DIAGS = "textDocument/publishDiagnostics"


@pytest.fixture(scope="module")
def client() -> Iterator[LspClient]:
    with LspClient(cwd=str(ROOT)) as c:
        c.initialize(str(ROOT), {"debounce": 0})
        yield c


def uri_of(path: Path) -> str:
    return path.resolve().as_uri()


_versions = iter(range(100, 100_000))


def reopen(c: LspClient, path: Path, text: str | None = None) -> dict[str, Any]:
    """Open (again) a document and return its first diagnostics. Each opening has a version
    of its own, so that diagnostics of an earlier one are never taken for these."""
    c.notify("textDocument/didClose", {"textDocument": {"uri": uri_of(path)}})
    version = next(_versions)
    uri = c.open(path, text, version)
    return c.notification(DIAGS, uri=uri, version=version)


def line_of(path: Path, needle: str) -> int:
    """0-based line of the first line containing `needle`."""
    return next(i for i, t in enumerate(path.read_text().split("\n")) if needle in t)


def test_initialize_announces_features() -> None:
    with LspClient(cwd=str(ROOT)) as c:
        caps = c.initialize(str(ROOT))["capabilities"]
    for name in (
        "hoverProvider",
        "definitionProvider",
        "referencesProvider",
        "documentSymbolProvider",
        "renameProvider",
        "completionProvider",
        "codeActionProvider",
    ):
        assert caps.get(name), name
    assert caps["textDocumentSync"]["change"] == 2  # incremental


def test_misspelt_name_in_a_shipped_spec_as_validate_reports_it(
    client: LspClient, tmp_path: Path
) -> None:
    bad = COLUMN.read_text().replace(*TYPO)
    diags = reopen(client, COLUMN, bad)["diagnostics"]
    first = diags[0]
    assert first["code"] == "E012"
    assert first["message"] == "unknown behavior 'AlignTailNge' (did you mean 'AlignTailNeg'?)"
    assert first["range"] == {
        "start": {"line": 9, "character": 24},
        "end": {"line": 9, "character": 36},
    }
    assert first["severity"] == 1 and first["source"] == "hitabc"
    # The same text on disk, through `hitabc validate --format json`: same codes, messages
    # and positions (the include made absolute keeps every line and column).
    copy = tmp_path / "column.hitab"
    copy.write_text(bad.replace('use "line.hitab"', f'use "{LINE}"'))
    out = subprocess.run(
        [sys.executable, "-m", "hitabc", "validate", "--format", "json", str(copy)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert out.returncode == 1
    cli = json.loads(out.stdout)["diagnostics"]
    mine = [d for d in cli if d["file"] == str(copy)]
    assert [(d["code"], d["message"], d["line"] - 1, d["column"] - 1) for d in mine] == [
        (
            d["code"],
            d["message"].split("\nhint: ")[0],
            d["range"]["start"]["line"],
            d["range"]["start"]["character"],
        )
        for d in diags
    ]
    reopen(client, COLUMN)


def test_change_is_checked_again(client: LspClient) -> None:
    uri = uri_of(COLUMN)
    assert reopen(client, COLUMN)["diagnostics"] == []
    client.change(uri, 1002, COLUMN.read_text().replace(*TYPO))
    note = client.notification(DIAGS, uri=uri, version=1002)
    assert [d["code"] for d in note["diagnostics"]] == ["E012", "E026"]
    client.change(uri, 1003, COLUMN.read_text())
    assert client.notification(DIAGS, uri=uri, version=1003)["diagnostics"] == []


def test_syntax_error_position(client: LspClient) -> None:
    text = COLUMN.read_text().replace("features TailProximal(H)", "features TailProximal(H")
    diags = reopen(client, COLUMN, text)["diagnostics"]
    assert diags[0]["code"] == "E001"
    assert diags[0]["range"]["start"]["line"] == 10
    reopen(client, COLUMN)


def test_an_open_buffer_stands_in_for_the_file_it_uses(client: LspClient) -> None:
    """Renaming InitHT in the line.hitab buffer (unsaved) breaks column.hitab, which uses it."""
    assert reopen(client, COLUMN)["diagnostics"] == []
    reopen(client, LINE)
    client.change(uri_of(LINE), 2002, LINE.read_text().replace("joint InitHT(X)", "joint Init(X)"))
    client.notification(DIAGS, uri=uri_of(LINE), version=2002)
    col = client.notification(DIAGS, uri=uri_of(COLUMN))  # re-checked after line.hitab
    assert [(d["code"], d["message"], d["range"]["start"]["line"]) for d in col["diagnostics"]] == [
        (
            "E012",
            "unknown behavior 'InitHT' (did you mean 'Init'?)",
            line_of(COLUMN, "states   InitHT(A)"),
        )
    ]
    client.change(uri_of(LINE), 2003, LINE.read_text())
    client.notification(DIAGS, uri=uri_of(LINE), version=2003)
    assert client.notification(DIAGS, uri=uri_of(COLUMN))["diagnostics"] == []


def test_hover_on_a_behavior(client: LspClient) -> None:
    reopen(client, COLUMN)
    line = line_of(COLUMN, "behavior FormCol(A)")
    hover = client.at("textDocument/hover", uri_of(COLUMN), line, 12)
    text = hover["contents"]["value"]
    assert "behavior FormCol(A) for Line" in text
    assert "states   AlignTailCol(A), FaceAway(T), FormLine(A), Done" in text
    assert "reads    FaceAway: HeadDone" in text
    assert "The paper's steps" in text  # the comment above the declaration
    assert hover["range"]["start"] == {"line": line, "character": 9}


def test_hover_on_a_primitive_feature_and_a_target(client: LspClient) -> None:
    reopen(client, BEHAVIORS)
    line = line_of(BEHAVIORS, "features DistanceTo(X)")
    text = client.at("textDocument/hover", uri_of(BEHAVIORS), line, 15)["contents"]["value"]
    assert "feature DistanceTo(X)" in text and "Distance from the agent to X." in text
    assert "units: world units, >= 0" in text
    reopen(client, COLUMN)
    line = line_of(COLUMN, "AlignTailNeg(H), Done")
    col = COLUMN.read_text().split("\n")[line].index("(H)") + 1
    text = client.at("textDocument/hover", uri_of(COLUMN), line, col)["contents"]["value"]
    assert "target H = closest(group 0)" in text


def test_definition_across_files(client: LspClient) -> None:
    reopen(client, COLUMN)
    line = line_of(COLUMN, "states   InitHT(A)")
    col = COLUMN.read_text().split("\n")[line].index("InitHT") + 2
    locs = client.at("textDocument/definition", uri_of(COLUMN), line, col)
    assert locs == [
        {
            "uri": uri_of(LINE),
            "range": {
                "start": {"line": line_of(LINE, "joint InitHT"), "character": 6},
                "end": {"line": line_of(LINE, "joint InitHT"), "character": 12},
            },
        }
    ]


def test_definition_of_a_state_in_a_rule(client: LspClient) -> None:
    trainer = SPECS / "trainer" / "behaviors.hitab"
    reopen(client, trainer)
    line = line_of(trainer, "Stop    -> Closer")
    target_col = trainer.read_text().split("\n")[line].index("Closer")
    locs = client.at("textDocument/definition", uri_of(trainer), line, target_col)
    decl_line = line_of(BEHAVIORS, "Closer = Approach(Y)")
    start = BEHAVIORS.read_text().split("\n")[decl_line].index("Closer")
    assert locs == [
        {
            "uri": uri_of(BEHAVIORS),
            "range": {
                "start": {"line": decl_line, "character": start},
                "end": {"line": decl_line, "character": start + len("Closer")},
            },
        }
    ]


def test_references_across_files(client: LspClient) -> None:
    reopen(client, BEHAVIORS)
    line = line_of(BEHAVIORS, "behavior GotoAvoid(X)")
    refs = client.at(
        "textDocument/references", uri_of(BEHAVIORS), line, 11, context={"includeDeclaration": True}
    )
    places = {
        (Path(r["uri"][len("file://") :]).relative_to(ROOT).as_posix(), r["range"]["start"]["line"])
        for r in refs
    }
    assert ("specs/formations/behaviors.hitab", line) in places
    assert ("specs/formations/behaviors.hitab", line_of(BEHAVIORS, "GotoHead  ")) in places
    trainer = SPECS / "trainer" / "behaviors.hitab"
    assert (
        "specs/formations/trainer/behaviors.hitab",
        line_of(trainer, "transitions for GotoAvoid"),
    ) in places
    assert ("specs/formations/trainer/behaviors.hitab", line_of(trainer, "GoHome")) in places


def _apply(texts: dict[str, str], edits: dict[str, list[dict[str, Any]]]) -> dict[str, str]:
    out = dict(texts)
    for uri, changes in edits.items():
        path = uri[len("file://") :]
        lines = out.get(path, Path(path).read_text()).split("\n")
        for e in sorted(
            changes,
            key=lambda e: (e["range"]["start"]["line"], e["range"]["start"]["character"]),
            reverse=True,
        ):
            s, t = e["range"]["start"], e["range"]["end"]
            assert s["line"] == t["line"]
            row = lines[s["line"]]
            lines[s["line"]] = row[: s["character"]] + e["newText"] + row[t["character"] :]
        out[path] = "\n".join(lines)
    return out


def test_rename_a_target_across_files(client: LspClient) -> None:
    reopen(client, ROBOT)
    line = line_of(ROBOT, "target CM ")
    edit = client.at("textDocument/rename", uri_of(ROBOT), line, 8, newName="ClosestMid")
    changes = edit["changes"]
    files = {Path(u[len("file://") :]).relative_to(ROOT).as_posix() for u in changes}
    assert {"specs/formations/robot.hitab", "specs/formations/behaviors.hitab"} <= files
    texts = _apply({}, changes)
    assert "target ClosestMid    = closest(group 2)" in texts[str(ROBOT)]
    assert "behavior CreateSpace      = MoveAwaySome(X: ClosestMid, Y: H)" in texts[str(BEHAVIORS)]
    root = str(SPECS / "trainer" / "formations.hitab")
    renamed = check([root], overlay=texts)
    assert renamed.diagnostics == check([root]).diagnostics == []


def test_rename_a_behavior_renames_its_plain_states(client: LspClient) -> None:
    reopen(client, LINE)
    line = line_of(LINE, "behavior FinishLine for Line")
    edit = client.at("textDocument/rename", uri_of(LINE), line, 12, newName="Finish")
    texts = _apply({}, edit["changes"])
    assert "reads    Finish: Done" in texts[str(LINE)]
    root = str(SPECS / "trainer" / "formations.hitab")
    assert check([root], overlay=texts).diagnostics == []


def test_rename_refuses_a_keyword(client: LspClient) -> None:
    reopen(client, ROBOT)
    with pytest.raises(RuntimeError, match="not a name"):
        client.at(
            "textDocument/rename", uri_of(ROBOT), line_of(ROBOT, "target CM "), 8, newName="states"
        )


def test_document_symbols(client: LspClient) -> None:
    reopen(client, COLUMN)
    syms = client.request("textDocument/documentSymbol", {"textDocument": {"uri": uri_of(COLUMN)}})
    assert [(s["name"], s["detail"]) for s in syms] == [
        ("AlignTailCol", "behavior"),
        ("FormCol", "behavior"),
        ("Column", "alias"),
        ("Column", "scenario"),
    ]
    assert [c["name"] for c in syms[0]["children"]] == ["InitHT", "AlignTailNeg", "Done"]


def test_completion(client: LspClient) -> None:
    """Snippets with the parameters, signatures as details; tests/test_lsp_complete.py has
    each context."""
    reopen(client, BEHAVIORS)
    line = line_of(BEHAVIORS, "features DistanceTo(X)")
    items = client.at("textDocument/completion", uri_of(BEHAVIORS), line, 13)["items"]
    by_label = {i["label"]: i for i in items}
    assert by_label["DistanceTo"]["insertText"] == "DistanceTo(${1:X})"
    assert by_label["DistanceTo"]["detail"] == "feature DistanceTo(X)"
    reopen(client, COLUMN)
    line = line_of(COLUMN, "states   AlignTailCol(A)")
    items = client.at("textDocument/completion", uri_of(COLUMN), line, 13)["items"]
    by_label = {i["label"]: i for i in items}
    assert by_label["FormLine"]["detail"] == "behavior FormLine(A) for Line"
    assert by_label["FormLine"]["insertText"] == "FormLine(${1:A})"
    col = COLUMN.read_text().split("\n")[line].index("(A)") + 1
    items = client.at("textDocument/completion", uri_of(COLUMN), line, col)["items"]
    assert {"A", "Goal"} <= {i["label"] for i in items}  # a parameter in scope, a target


def test_quick_fix_for_did_you_mean(client: LspClient) -> None:
    bad = COLUMN.read_text().replace(*TYPO)
    diags = reopen(client, COLUMN, bad)["diagnostics"]
    actions = client.request(
        "textDocument/codeAction",
        {
            "textDocument": {"uri": uri_of(COLUMN)},
            "range": diags[0]["range"],
            "context": {"diagnostics": diags[:1]},
        },
    )
    assert [a["title"] for a in actions] == ["Change to 'AlignTailNeg'"]
    fixed = _apply({str(COLUMN): bad}, actions[0]["edit"]["changes"])[str(COLUMN)]
    assert fixed == COLUMN.read_text()
    reopen(client, COLUMN)


def test_quick_fix_adds_a_missing_primitive(client: LspClient, tmp_path: Path) -> None:
    spec = tmp_path / "bot.hitab"
    text = (
        "hitab 1\nagent Bot {\n    atomic  Forward\n    feature AngleTo(X)\n}\n"
        'target G = marker "G"\n'
        "behavior Go for Bot {\n    states   Forward, Done\n"
        "    features AngleTo(G), DistanceTo(G)\n}\n"
    )
    spec.write_text(text)
    diags = reopen(client, spec)["diagnostics"]
    assert [d["code"] for d in diags] == ["E022"]
    actions = client.request(
        "textDocument/codeAction",
        {
            "textDocument": {"uri": uri_of(spec)},
            "range": diags[0]["range"],
            "context": {"diagnostics": diags},
        },
    )
    assert [a["title"] for a in actions] == ["Add 'DistanceTo' to agent Bot"]
    fixed = _apply({}, actions[0]["edit"]["changes"])[str(spec)]
    assert "    feature AngleTo(X), DistanceTo(X)\n" in fixed


def test_formatting_gives_the_layout_of_fmt(client: LspClient) -> None:
    messy = COLUMN.read_text().replace("states   InitHT(A)", "states InitHT( A )")
    reopen(client, COLUMN, messy)
    edits = client.request(
        "textDocument/formatting",
        {"textDocument": {"uri": uri_of(COLUMN)}, "options": {"tabSize": 4, "insertSpaces": True}},
    )
    assert [e["newText"] for e in edits] == [COLUMN.read_text()]
    reopen(client, COLUMN)
