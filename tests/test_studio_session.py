"""The studio's session (no browser): presses record what `hitabc demonstrate` records,
testing mode corrects and retrains, samples are undone, saved, loaded and trained from; the
server refuses every request without its token."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import ROOT, run_cli
from starlette.testclient import TestClient

from hitabc.compiler.pipeline import library_from
from hitabc.learning.demonstrate import Demonstrator, DemoPlan
from hitabc.learning.samples import CSV_DIGITS, Sample, demo_row, load_demos
from hitabc.learning.train import train_library
from hitabc.library.files import load_library
from hitabc.library.model import LibraryData
from hitabc.runtime.program import RuntimeProgram
from hitabc.studio.server import Studio, create_app
from hitabc.studio.session import TESTING, Replay, StudioSession, load_session_demos

TRAINER = ROOT / "specs" / "formations" / "trainer" / "behaviors.hitab"
GOHOME = ROOT / "tests" / "specs" / "studio" / "gohome.hitab"


@pytest.fixture(scope="module")
def trainer() -> LibraryData:
    return library_from(str(TRAINER))


@pytest.fixture(scope="module")
def gohome() -> LibraryData:
    return library_from(str(GOHOME))


def csv_rows(samples: list[Sample]) -> list[list[str]]:
    """The rows of a demonstration CSV of samples, as demonstrate and the studio write them."""
    return [demo_row(s, CSV_DIGITS) for s in samples]


def replay_presses(session: StudioSession, switches: list[Any]) -> None:
    """Press what the scripted trainer switched to, at the tick it switched."""
    for p in switches:
        while session.engine.tick < p.step:
            session.step()
        session.press(p.next_state, ("agent", int(p.agent)))
        session.step()


@pytest.mark.parametrize(
    ("behavior", "entry", "seed"),
    [("GotoAvoid", "GoHome", 3), ("GotoAvoid", "GoHome", 4), ("AlignFront", "FaceHome", 5)],
)
@pytest.mark.parametrize("before", [True, False])
def test_studio_records_what_demonstrate_records_for_the_same_presses(
    trainer: LibraryData, behavior: str, entry: str, seed: int, before: bool
) -> None:
    demo = Demonstrator(
        RuntimeProgram(trainer),
        DemoPlan(behavior, entry, {"*": 1}, episodes=1, rounds=1, seed=seed, before_samples=before),
    )
    demo.run()
    switches = [s for s in demo.samples if s.kind == "switch"]
    assert len(switches) >= 2
    session = StudioSession(trainer, entry, {"*": 1}, behavior=behavior, seed=seed, before=before)
    replay_presses(session, switches)
    assert csv_rows(session.store.samples) == csv_rows(demo.samples)
    # the tick before each switch is there exactly when asked for
    ticks_before = {w.step - 1 for w in switches}
    assert (
        any(s.kind == "continuation" and s.step in ticks_before for s in session.store.samples)
        == before
    )


def test_a_press_records_the_features_the_panel_shows(gohome: LibraryData) -> None:
    s = StudioSession(gohome, "GoHome", {"*": 1}, behavior="GotoAvoid", seed=1, before=False)
    assert [b["state"] for b in s.states()] == ["MoveToward", "Done"]
    assert [b["key"] for b in s.states()] == ["1", "2"]
    s.step(3)
    shown = s.panel()
    assert shown is not None and shown["trained_level"] == 0
    assert shown["levels"][0]["state"] == "Start"
    value = shown["levels"][0]["features"][0]["value"]
    s.press("MoveToward")
    s.step()
    rows = s.sample_rows()
    assert [(r["state"], r["next_state"], r["kind"], r["step"]) for r in rows] == [
        ("Start", "MoveToward", "switch", 3),
        ("MoveToward", "MoveToward", "continuation", 3),
    ]
    assert rows[0]["features"] == [value]
    assert s.panel()["levels"][0]["state"] == "MoveToward"  # type: ignore[index]


def test_training_mode_stays_until_pressed_and_undo_removes_a_press(gohome: LibraryData) -> None:
    s = StudioSession(gohome, "GoHome", {"*": 1}, behavior="GotoAvoid", seed=2)
    start = s.engine.world.pos.copy()
    s.step(10)
    assert np.allclose(s.engine.world.pos, start)  # Start does nothing, and nobody pressed
    assert s.sample_rows() == []
    s.reset(2)
    assert s.episode == 1 and s.engine.tick == 0
    s.press("MoveToward")
    s.step(5)
    s.press("Done")
    s.step()
    assert [r["kind"] for r in s.sample_rows()] == [
        "switch",
        "continuation",
        "continuation",
        "switch",
    ]
    assert s.undo() == 2  # the Done press and its tick before
    assert [r["next_state"] for r in s.sample_rows()] == ["MoveToward", "MoveToward"]
    s.delete(1)
    assert [r["kind"] for r in s.sample_rows()] == ["switch"]


def demonstrate_by_hand(s: StudioSession, threshold: float = 1.6) -> None:
    """The scripted person: go, and stop within `threshold` of the goal."""
    s.press("MoveToward")
    s.step()
    for _ in range(400):
        panel = s.panel()
        assert panel is not None
        if panel["levels"] and panel["levels"][0]["features"][0]["value"] <= threshold:
            s.press("Done")
            s.step()
            return
        s.step()
    raise AssertionError("the agent never got home")


def test_testing_mode_runs_the_learned_behavior_and_a_press_corrects_it(
    gohome: LibraryData,
) -> None:
    s = StudioSession(gohome, "GoHome", {"*": 1}, behavior="GotoAvoid", seed=0)
    demonstrate_by_hand(s)
    assert s.done()
    s.set_mode(TESTING)
    assert s.trained is not None
    assert "decision tree" in s.explain_text() or "always" in s.explain_text()
    svg = s.svg()
    assert "<svg" in svg and "MoveToward" in svg
    s.reset(50)
    for _ in range(300):
        s.step()
        if s.done():
            break
    assert s.done()  # the learned transitions took it home on a seed never demonstrated
    # a correction: in testing mode a press is one sample, and the behavior is retrained
    before = len(s.store.samples)
    s.reset(51)
    s.step(2)
    s.press("MoveToward")  # already there: "keep going" at these features
    s.step()
    rows = s.sample_rows()
    assert len(rows) == before + 1
    assert (rows[-1]["state"], rows[-1]["next_state"], rows[-1]["kind"]) == (
        "MoveToward",
        "MoveToward",
        "continuation",
    )
    assert s.trained.training is not None
    assert s.trained.training.samples["GotoAvoid"]["MoveToward"] == sum(
        1 for r in rows if r["state"] == "MoveToward"
    )


def test_saved_demonstrations_train_with_hitabc_train_and_load_again(
    gohome: LibraryData, tmp_path: Path
) -> None:
    s = StudioSession(
        gohome, "GoHome", {"*": 1}, behavior="GotoAvoid", seed=0, demos_dir=str(tmp_path)
    )
    demonstrate_by_hand(s)
    path = Path(s.save_demos())
    assert path == tmp_path / "GotoAvoid.csv"
    assert path.read_text() == s.csv_text()
    assert (
        path.read_text().splitlines()[0]
        == "behavior,episode,step,agent,state,next_state,kind,DistanceTo(X)"
    )
    trained = train_library(gohome, [tmp_path])
    assert trained.training is not None
    assert trained.training.samples["GotoAvoid"] == {"MoveToward": 3, "Start": 1}
    lib_path = tmp_path / "trained.json"
    s.save_library(str(lib_path))
    saved = load_library(lib_path)
    assert saved["behaviors"]["GotoAvoid"] == trained.behaviors["GotoAvoid"].to_json()
    # a second session continues: the samples come back, the episodes go on
    again = StudioSession(
        gohome,
        "GoHome",
        {"*": 1},
        behavior="GotoAvoid",
        seed=7,
        demos=load_session_demos([str(tmp_path)], gohome),
        demos_dir=str(tmp_path),
    )
    assert len(again.store.samples) == 4 and again.episode == 1
    assert again.trained is not None
    demonstrate_by_hand(again)
    again.save_demos()
    rows = load_demos([path], gohome).samples["GotoAvoid"]
    assert len(rows) == 8 and {r.episode for r in rows} == {0, 1}
    assert not list(tmp_path.glob("*.bak*"))  # it was the file loaded: nothing to keep


def test_saving_over_a_file_not_loaded_keeps_it(gohome: LibraryData, tmp_path: Path) -> None:
    earlier = tmp_path / "GotoAvoid.csv"
    earlier.write_text(
        "behavior,episode,step,agent,state,next_state,kind,DistanceTo(X)\n"
        "GotoAvoid,0,0,0,Start,MoveToward,switch,5.0\n"
    )
    s = StudioSession(
        gohome, "GoHome", {"*": 1}, behavior="GotoAvoid", seed=0, demos_dir=str(tmp_path)
    )
    demonstrate_by_hand(s)
    s.save_demos()
    assert (tmp_path / "GotoAvoid.csv.bak").read_text().endswith("switch,5.0\n")
    assert len(load_demos([earlier], gohome).samples["GotoAvoid"]) == 4


def test_watching_a_trained_library() -> None:
    spec = library_from(str(ROOT / "specs" / "formations" / "formations.hitab"))
    demos = load_session_demos([str(ROOT / "specs" / "formations" / "demos")], spec)
    trained = train_library(spec, [ROOT / "specs" / "formations" / "demos"])
    s = StudioSession(trained, "Column", {"Mid": 3}, watch=True, demos=demos)
    assert s.states() == [] and s.scene()["behaviors"] == []
    s.step(40)
    labels = s.frame()["label"]
    assert any(label != "-/-" for label in labels)
    with pytest.raises(Exception, match="nothing is being trained"):
        s.press("Done")


def test_replay_of_a_trace(tmp_path: Path) -> None:
    trace = tmp_path / "run.csv"
    result = run_cli(
        "run",
        str(ROOT / "specs" / "formations" / "formations.hitab"),
        "-b",
        "Column",
        "--agents",
        "Mid=2",
        "--steps",
        "30",
        "--trace",
        str(trace),
        "--trace-every",
        "10",
        "-q",
    )
    assert result.exit_code == 0, result.output
    r = Replay(str(trace))
    assert r.ticks == [10, 20, 30]
    assert len(r.frames[0]["x"]) == 4
    assert r.scene()["replay"] is True


# -- the server --------------------------------------------------------------------------
@pytest.fixture
def client(gohome: LibraryData) -> TestClient:
    studio = Studio(StudioSession(gohome, "GoHome", {"*": 1}, behavior="GotoAvoid"))
    return TestClient(create_app(studio, "s3cret"))


@pytest.mark.parametrize(
    "path", ["/", "/static/studio.js", "/api/status", "/api/svg", "/api/samples.csv"]
)
def test_every_request_needs_the_token(client: TestClient, path: str) -> None:
    assert client.get(path).status_code == 403
    assert client.get(path + "?token=wrong").status_code == 403
    assert client.get(path + "?token=s3cret").status_code == 200
    assert client.get(path, headers={"X-Studio-Token": "s3cret"}).status_code == 200


def test_commands_need_the_token_and_the_page_sets_a_cookie(client: TestClient) -> None:
    assert client.post("/api/command", json={"op": "step"}).status_code == 403
    page = client.get("/?token=s3cret")
    assert "hitabc_studio" in page.headers["set-cookie"]
    reply = client.post("/api/command", json={"op": "press", "state": "MoveToward"})
    assert reply.status_code == 200  # the cookie carries the token now
    assert [s["next_state"] for s in reply.json()["samples"]] == ["MoveToward", "MoveToward"]
    bad = client.post("/api/command", json={"op": "press", "state": "Fly"})
    assert bad.status_code == 400 and "'Fly' is not a state of GotoAvoid" in bad.json()["error"]


def test_the_websocket_needs_the_token(client: TestClient) -> None:
    from starlette.websockets import WebSocketDisconnect

    with pytest.raises(WebSocketDisconnect), client.websocket_connect("/ws") as ws:
        ws.receive_text()
    with client.websocket_connect("/ws?token=s3cret") as ws:
        ws.send_json({"op": "step"})
        assert ws.receive_json()["status"]["frame"]["tick"] == 1


def test_a_busy_port_is_an_error() -> None:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(1)
    port = sock.getsockname()[1]
    try:
        result = run_cli(
            "studio",
            str(GOHOME),
            "--scenario",
            "GoHome",
            "--train",
            "GotoAvoid",
            "--port",
            str(port),
            "--no-browser",
        )
    finally:
        sock.close()
    assert result.exit_code == 1
    assert f"port {port} on 127.0.0.1 is already in use" in result.stderr


def test_an_unknown_scenario_is_an_error() -> None:
    result = run_cli("studio", str(GOHOME), "--scenario", "Nowhere", "--no-browser")
    assert result.exit_code == 1
    assert "unknown entry 'Nowhere'" in result.stderr


def test_a_flag_raised_inside_a_tick_is_pressed_on_the_next_and_learned() -> None:
    """A controller's step ends on its sub-behavior's Done, raised inside the tick: the
    person sees it after the tick and presses on the next, and the tick before (what the
    page showed when the person let a tick run) has the flag down, so the switch is learned
    on the flag."""
    column = library_from(str(ROOT / "specs" / "formations" / "trainer" / "column.hitab"))
    s = StudioSession(column, "Column", {"Mid": 3}, behavior="FormCol", seed=0)
    after = {
        "Start": ("AlignTailCol", None),
        "AlignTailCol": ("FaceAway", "Done"),
        "FaceAway": ("FormLine", "HeadDone"),
        "FormLine": ("Done", "Done"),
    }
    for _ in range(3000):
        panel = s.panel()
        assert panel is not None and panel["kind"] == "controller"
        level = panel["levels"][panel["trained_level"]]
        state, flag = after[level["state"]]
        values = {f["name"]: f["value"] for f in level["features"]}
        if flag is None or values[flag] > 0.5:
            s.press(state)
        s.step()
        if s.done():
            break
    assert s.done()
    rows = s.sample_rows()
    names = list(column.behaviors["FormCol"].features)
    for i, r in enumerate(rows):
        if r["kind"] == "switch" and r["state"] != "Start":
            flag = names.index(after[r["state"]][1])
            before = rows[i - 1]
            assert (before["kind"], before["step"]) == ("continuation", r["step"] - 1)
            assert (before["features"][flag], r["features"][flag]) == (0.0, 1.0)
    assert len(rows) == 10
    s.train()
    assert "else:\n      -> FaceAway" in s.explain_text()
