"""Completion that fits where the cursor is, and buffers with no file, through the protocol:
a child `python -m hitabc lsp`, as an editor drives it (docs/editors.md)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hitabc.editor.client import LspClient

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs" / "formations"
TRAINER = SPECS / "trainer" / "column.hitab"
COLUMN = SPECS / "column.hitab"
BEHAVIORS = SPECS / "behaviors.hitab"
DIAGS = "textDocument/publishDiagnostics"


@pytest.fixture(scope="module")
def client() -> Iterator[LspClient]:
    with LspClient(cwd=str(ROOT)) as c:
        c.initialize(str(ROOT), {"debounce": 0})
        yield c


_versions = iter(range(100, 100_000))


def opened(c: LspClient, path: Path, text: str | None = None) -> tuple[str, list[str]]:
    """Open a document (again, with its own version) and wait for its diagnostics; its URI
    and its lines."""
    uri = path.resolve().as_uri()
    c.notify("textDocument/didClose", {"textDocument": {"uri": uri}})
    version = next(_versions)
    c.open(path, text, version)
    c.notification(DIAGS, uri=uri, version=version)
    return uri, (path.read_text() if text is None else text).split("\n")


def complete(c: LspClient, uri: str, line: int, col: int) -> list[dict[str, Any]]:
    items: list[dict[str, Any]] = c.at("textDocument/completion", uri, line, col)["items"]
    return items


def labels(items: list[dict[str, Any]]) -> list[str]:
    return [i["label"] for i in items]


def find(lines: list[str], needle: str) -> tuple[int, int]:
    """(line, column just after `needle`) of its first occurrence."""
    row = next(i for i, t in enumerate(lines) if needle in t)
    return row, lines[row].index(needle) + len(needle)


def test_after_an_arrow_the_states_of_the_enclosing_behavior(client: LspClient) -> None:
    uri, lines = opened(client, TRAINER)
    # `transitions for FormCol` (the behavior is declared in another file)
    row, col = find(lines, "FaceAway     -> ")
    assert labels(complete(client, uri, row, col)) == [
        "AlignTailCol",
        "FaceAway",
        "FormLine",
        "Done",
    ]
    # a behavior's own transitions block: its states, and the built-in Done
    row, col = find(lines, "Start        -> ")
    row = next(i for i in range(row, len(lines)) if "AlignTailCol -> Done" in lines[i])
    col = lines[row].index("-> ") + 3
    items = complete(client, uri, row, col)
    assert labels(items) == ["AlignTailCol", "Done"]
    assert items[0]["detail"] == "state of CircleDrillColAt"
    # at the start of a rule: Start too
    assert labels(complete(client, uri, row, 4)) == ["Start", "AlignTailCol", "Done"]


def test_a_rule_being_typed_still_gets_its_states(client: LspClient) -> None:
    """The new line does not parse; the states come from the last text that did."""
    text = TRAINER.read_text().replace(
        "    FormLine     -> Done         when Done > 0.5\n",
        "    FormLine     -> Done         when Done > 0.5\n    FormLine -> \n",
    )
    uri, lines = opened(client, TRAINER)
    client.change(uri, 5000, text)
    note = client.notification(DIAGS, uri=uri, version=5000)
    assert note["diagnostics"][0]["code"] == "E001"
    row, col = find(text.split("\n"), "    FormLine -> ")
    assert labels(complete(client, uri, row, col)) == [
        "AlignTailCol",
        "FaceAway",
        "FormLine",
        "Done",
    ]
    opened(client, TRAINER)


def test_in_a_condition_the_features_in_scope(client: LspClient) -> None:
    uri, lines = opened(client, TRAINER)
    row, col = find(lines, "FaceAway     -> FormLine     when ")
    got = labels(complete(client, uri, row, col))
    # FormCol runs on the Line controller: its group features, Done, the condition words
    assert got[:2] == ["Done", "Finished"]
    assert {"HeadDone", "MidsBetween", "TailProximal", "TailAligned", "MidsDone"} <= set(got)
    assert {"and", "or", "not"} <= set(got)
    assert "DistanceTo" not in got and "behavior" not in got and "FormLine" not in got
    # a behavior of the Robot: the agent type's feature primitives
    uri, lines = opened(client, BEHAVIORS)
    row, col = find(lines, "    features ")
    got = labels(complete(client, uri, row, col))
    assert got[:4] == ["Done", "Finished", "DistanceTo", "AngleTo"] and "HeadDone" not in got
    assert "Forward" not in got  # an atomic primitive is no feature


def test_after_an_open_parenthesis_the_parameters_and_values(client: LspClient) -> None:
    uri, lines = opened(client, BEHAVIORS)
    row, col = find(lines, "features DistanceTo(")
    items = complete(client, uri, row, col)
    assert items[0]["label"] == "X:" and items[0]["insertText"] == "X: "
    assert items[0]["detail"] == "parameter 1 of DistanceTo(X)"
    got = labels(items)
    assert {"Goal", "Me", "H", "T", "CM"} <= set(got)  # the targets
    assert "X" in got  # the behavior's own parameter
    assert "states" not in got and "AngleTo" not in got
    # a group feature's parameters, by position
    uri, lines = opened(client, TRAINER)
    row, col = find(lines, "when TailAligned(Me, ")
    items = complete(client, uri, row, col)
    assert labels(items)[:3] == ["X:", "Y:", "Z:"]
    assert items[1]["detail"] == "parameter 2 of TailAligned(X, Y, Z)"


def test_top_level_and_behavior_keywords(client: LspClient) -> None:
    uri, lines = opened(client, COLUMN)
    blank = lines.index("", 4)
    assert labels(complete(client, uri, blank, 0)) == [
        "use",
        "agent",
        "target",
        "behavior",
        "controller",
        "joint",
        "group",
        "transitions",
        "scenario",
    ]
    row, _ = find(lines, "    states   InitHT(A)")
    assert labels(complete(client, uri, row, 4)) == [
        "states",
        "features",
        "reads",
        "start",
        "transitions",
        "learner",
    ]
    row, col = find(lines, "behavior AlignTailCol(A) for ")
    assert set(labels(complete(client, uri, row, col))) == {"Robot", "Line"}
    row, col = find(lines, "# The column formation: the ")
    assert complete(client, uri, row, col) == []  # nothing inside a comment
    row, col = find(lines, 'use "line.')
    item = next(i for i in complete(client, uri, row, col) if i["label"] == "line.hitab")
    assert item["textEdit"] == {  # replaces what was typed inside the quotes
        "range": {
            "start": {"line": row, "character": col - 5},
            "end": {"line": row, "character": col},
        },
        "newText": "line.hitab",
    }


def test_use_offers_spec_files(client: LspClient) -> None:
    uri, lines = opened(client, TRAINER)
    row, col = find(lines, 'use "')
    items = complete(client, uri, row, col)
    got = labels(items)
    assert "line.hitab" in got and "behaviors.hitab" in got
    assert "column.hitab" not in got  # not the buffer itself
    assert all(i["kind"] == 17 for i in items)  # File


def test_scenario_lines_offer_groups_markers_and_behaviors(client: LspClient) -> None:
    uri, lines = opened(client, COLUMN)
    row, col = find(lines, "    place    ")
    assert labels(complete(client, uri, row, col)) == ["Head", "Tail", "Mid", "Robot"]
    row, col = find(lines, "    entry    ")
    assert "Column" in labels(complete(client, uri, row, col))
    row, col = find(lines, "formation(Head, Tail, ")
    assert labels(complete(client, uri, row, col)) == ["HomeBase", "Goal"]
    row, col = find(lines, "formation(")
    assert labels(complete(client, uri, row, col)) == ["Head", "Tail", "Mid"]
    row, col = find(lines, "    success  ")
    got = labels(complete(client, uri, row, col))
    assert {"Head", "HomeBase", "formation", "distance", "all", "count"} <= set(got)
    row, _ = find(lines, "    steps    6000")
    assert labels(complete(client, uri, row, 4))[:3] == ["entry", "field", "marker"]


UNTITLED = "untitled:Untitled-1"
UNTITLED_TEXT = """hitab 1
use "specs/formations/robot.hitab"

behavior Wander for Robot {
    states   Forward, MoveToward(Goal), Stpo
    features DistanceTo(Goal)
}
"""


def test_a_buffer_with_no_file_is_checked(client: LspClient) -> None:
    """`untitled:` buffers: diagnostics as for a file, `use` resolved from the workspace
    root."""
    client.notify(
        "textDocument/didOpen",
        {
            "textDocument": {
                "uri": UNTITLED,
                "languageId": "hitab",
                "version": 1,
                "text": UNTITLED_TEXT,
            }
        },
    )
    diags = client.notification(DIAGS, uri=UNTITLED, version=1)["diagnostics"]
    assert [(d["code"], d["range"]["start"], d["message"]) for d in diags] == [
        (
            "E012",
            {"line": 4, "character": 40},
            "unknown behavior 'Stpo' (did you mean 'Stop'?)",
        )
    ]
    hover = client.at("textDocument/hover", UNTITLED, *find(UNTITLED_TEXT.split("\n"), "(Go"))
    assert "target Goal = marker" in hover["contents"]["value"]
    locs = client.at("textDocument/definition", UNTITLED, 3, 10)
    assert locs[0]["uri"] == UNTITLED and locs[0]["range"]["start"] == {"line": 3, "character": 9}
    row, col = find(UNTITLED_TEXT.split("\n"), "features ")
    assert "DistanceTo" in labels(complete(client, UNTITLED, row, col))
    fixed = UNTITLED_TEXT.replace("Stpo", "Stop")
    client.change(UNTITLED, 2, fixed)
    assert client.notification(DIAGS, uri=UNTITLED, version=2)["diagnostics"] == []
    client.notify("textDocument/didClose", {"textDocument": {"uri": UNTITLED}})


def test_the_server_keeps_no_parsed_files(tmp_path: Path) -> None:
    """`hitabc lsp` runs through the command line, which keeps parsed files; the server
    parses every version of a buffer in memory only."""
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path))
    env.pop("HITABC_NO_CACHE", None)
    with LspClient(cwd=str(ROOT), env=env) as c:
        c.initialize(str(ROOT), {"debounce": 0})
        uri = c.open(COLUMN, None, 1)
        c.notification(DIAGS, uri=uri, version=1)
        c.change(uri, 2, COLUMN.read_text().replace("hold 300", "hold 301"))
        c.notification(DIAGS, uri=uri, version=2)
    assert (tmp_path / "hitabc").is_dir()  # the parser's tables are kept
    assert not (tmp_path / "hitabc" / "parsed").exists()
