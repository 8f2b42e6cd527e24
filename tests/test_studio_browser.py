"""The studio in a real browser: headless Chromium (Debian's, /usr/bin/chromium) driven by
Playwright. The page loads without console errors and draws; the token is required; a key
press records the sample the API says; and a scripted person demonstrates GotoAvoid by
pressing keys while reading the page, trains it, and the learned behavior goes home on
seeds it was never shown. The screenshots in docs/studio.md are taken here."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import ROOT, run_cli

CHROMIUM = Path("/usr/bin/chromium")
playwright_api = pytest.importorskip("playwright.sync_api")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium (make chromium)"),
]

GOHOME = ROOT / "tests" / "specs" / "studio" / "gohome.hitab"
FORMATIONS = ROOT / "specs" / "formations" / "formations.hitab"
DOCS = ROOT / "docs"
#: GotoAvoid's trainer (specs/formations/trainer/behaviors.hitab) stops within this of X.
HOME = 1.6


class Server:
    """`hitabc studio ... --port 0 --no-browser` in a subprocess, its URL read from stdout."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "from hitabc.cli import main; main()",
                *args,
                "--port",
                "0",
                "--no-browser",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        match = re.search(r"(http://127\.0\.0\.1:(\d+)/\?token=(\S+))", line)
        if match is None:
            self.proc.kill()
            raise AssertionError(f"no URL printed: {line!r} {self.proc.stderr.read()!r}")
        self.url, self.port, self.token = match.group(1), match.group(2), match.group(3)
        self.base = f"http://127.0.0.1:{self.port}"

    def stop(self) -> int:
        """Ctrl-C, as a person stops it; the exit code."""
        self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=20)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    pg = context.new_page()
    pg.console_errors = []  # type: ignore[attr-defined]
    pg.on("console", lambda m: pg.console_errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: pg.console_errors.append(str(e)))
    yield pg
    context.close()


def api(page: Any, server: Server, path: str = "/api/status") -> Any:
    r = page.request.get(server.base + path, headers={"X-Studio-Token": server.token})
    assert r.ok, r.status
    return r.json()


def canvas_is_drawn(page: Any) -> bool:
    return bool(
        page.evaluate("""() => {
        const c = document.getElementById('canvas');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let coloured = 0;
        for (let i = 0; i < d.length; i += 4 * 7)
            if (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200) coloured++;
        return coloured > 30;
    }""")
    )


def wait_for(predicate: Any, timeout: float = 20.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.03)
    raise AssertionError(f"timed out waiting for {what}")


def test_the_formations_page_loads_draws_and_needs_the_token(browser: Any, page: Any) -> None:
    server = Server(
        "studio", str(FORMATIONS), "--scenario", "Column", "--agents", "Mid=3", "--train", "FormCol"
    )
    try:
        # without the token: refused, for the page, its script, the API and the websocket
        for path in ("/", "/static/studio.js", "/api/status"):
            assert page.request.get(server.base + path).status == 403
        page.goto(server.url)
        wait_for(lambda: canvas_is_drawn(page), what="a drawn canvas")
        assert page.locator("#buttons button").all_inner_texts() == [
            "1AlignTailCol",
            "2FaceAway",
            "3FormLine",
            "4Done",
        ]
        # a websocket from a browser without the page's cookie and without the token
        stranger = browser.new_context()
        try:
            closed = stranger.new_page().evaluate(
                """(url) => new Promise((done) => {
                const ws = new WebSocket(url);
                ws.onmessage = () => done('message');
                ws.onclose = () => done('closed');
            })""",
                f"ws://127.0.0.1:{server.port}/ws",
            )
        finally:
            stranger.close()
        assert closed == "closed"
        page.keyboard.press("1")  # the controller leaves Start for AlignTailCol
        page.keyboard.press("Space")
        wait_for(lambda: api(page, server)["frame"]["tick"] > 60, what="60 ticks")
        page.keyboard.press("Space")
        page.wait_for_timeout(300)
        page.screenshot(path=str(DOCS / "studio-training.png"))
        assert page.console_errors == []  # type: ignore[attr-defined]
    finally:
        assert server.stop() == 0  # Ctrl-C stops it cleanly


def test_a_key_press_records_the_sample_the_api_says(page: Any) -> None:
    server = Server(
        "studio",
        str(GOHOME),
        "--scenario",
        "GoHome",
        "--train",
        "GotoAvoid",
        "--demos",
        str(ROOT / "tests" / "specs" / "studio" / "no-demos"),
    )
    try:
        page.goto(server.url)
        wait_for(lambda: canvas_is_drawn(page), what="a drawn canvas")
        status = api(page, server)
        panel = status["frame"]["selected"]
        assert panel["levels"][0]["state"] == "Start" and status["samples"] == []
        shown = page.locator('.level.trained .feature[data-name="DistanceTo(X)"]')
        value = float(shown.get_attribute("data-value"))
        assert value == panel["levels"][0]["features"][0]["value"]
        page.keyboard.press("1")
        wait_for(lambda: len(api(page, server)["samples"]) == 2, what="the press's samples")
        samples = api(page, server)["samples"]
        assert [
            (s["state"], s["next_state"], s["kind"], s["step"], s["features"]) for s in samples
        ] == [
            ("Start", "MoveToward", "switch", 0, [value]),
            ("MoveToward", "MoveToward", "continuation", 0, [value]),
        ]
        csv = page.request.get(
            server.base + "/api/samples.csv", headers={"X-Studio-Token": server.token}
        ).text()
        assert csv.splitlines()[1] == f"GotoAvoid,0,0,0,Start,MoveToward,switch,{value!r}"
        page.keyboard.press("Backspace")  # undo the press
        wait_for(lambda: api(page, server)["samples"] == [], what="the undo")
        assert page.console_errors == []  # type: ignore[attr-defined]
    finally:
        assert server.stop() == 0


def shown_distance(page: Any) -> float:
    """DistanceTo(X) as the page shows it for the selected agent."""
    feature = page.locator('.level.trained .feature[data-name="DistanceTo(X)"]')
    return float(feature.get_attribute("data-value"))


def demonstrate_episode(page: Any, server: Server) -> None:
    """The scripted person, as a careful trainer works: press MoveToward (1) and play; when
    the page shows the agent near X, pause and step (.) tick by tick, reading the page, and
    press Done (2) at the first tick within HOME of X; then wait for the episode to end."""
    page.select_option("#speed", "0.25")  # a quarter of 30 ticks a second
    page.keyboard.press("1")
    page.keyboard.press("Space")
    page.wait_for_function(
        """(near) => {
        const f = document.querySelector('.level.trained .feature[data-name="DistanceTo(X)"]');
        return f !== null && parseFloat(f.dataset.value) <= near;
    }""",
        arg=HOME + 4.0,
        timeout=60_000,
    )
    page.keyboard.press("Space")
    wait_for(lambda: not api(page, server)["playing"], what="the pause")
    for _ in range(100):
        tick = api(page, server)["frame"]["tick"]
        page.wait_for_function("(t) => window.studio.frame.tick === t", arg=tick)
        if shown_distance(page) <= HOME:
            page.keyboard.press("2")
            break
        page.keyboard.press(".")
        page.wait_for_function("(t) => window.studio.frame.tick > t", arg=tick)
    else:
        raise AssertionError("the agent never came home")
    wait_for(lambda: api(page, server)["frame"]["done"], what="the episode's end")


def test_a_person_demonstrates_gotoavoid_in_the_browser_and_it_is_learned(
    page: Any, tmp_path: Path
) -> None:
    demos = tmp_path / "demos"
    server = Server(
        "studio",
        str(GOHOME),
        "--scenario",
        "GoHome",
        "--train",
        "GotoAvoid",
        "--demos",
        str(demos),
        "--seed",
        "0",
    )
    try:
        page.goto(server.url)
        wait_for(lambda: canvas_is_drawn(page), what="a drawn canvas")
        demonstrate_episode(page, server)
        samples = api(page, server)["samples"]
        assert [(s["state"], s["next_state"], s["kind"]) for s in samples] == [
            ("Start", "MoveToward", "switch"),
            ("MoveToward", "MoveToward", "continuation"),
            ("MoveToward", "MoveToward", "continuation"),
            ("MoveToward", "Done", "switch"),
        ]
        page.keyboard.press("Enter")  # train, and test
        wait_for(lambda: api(page, server)["scene"]["mode"] == "testing", what="testing mode")
        wait_for(
            lambda: "decision tree" in page.locator("#explain").inner_text(),
            what="the learned transitions",
        )
        page.keyboard.press("Shift+R")  # a new seed
        page.keyboard.press("Space")
        wait_for(lambda: api(page, server)["frame"]["tick"] > 8, what="the learned run")
        page.keyboard.press("Space")
        page.wait_for_timeout(400)
        assert page.locator("#hfa svg").count() == 1
        page.screenshot(path=str(DOCS / "studio-testing.png"))
        page.click("#save-demos")
        page.fill("#library-path", str(tmp_path / "trained.json"))
        page.click("#save-library")
        wait_for(lambda: (tmp_path / "trained.json").exists(), what="the trained library")
        assert page.console_errors == []  # type: ignore[attr-defined]
    finally:
        assert server.stop() == 0
    # the CSV trains with `hitabc train`, and the learned behavior goes home on seeds it
    # was never demonstrated on
    out = tmp_path / "again.json"
    result = run_cli("train", str(GOHOME), "--demos", str(demos), "-o", str(out))
    assert result.exit_code == 0, result.output
    assert "GotoAvoid: 4 samples (MoveToward 3, Start 1)" in result.output
    from hitabc.library.files import read_library
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.simulate import simulate

    library = read_library(out)
    assert library.behaviors == read_library(tmp_path / "trained.json").behaviors
    program = RuntimeProgram(library)
    for seed in (100, 101, 102):
        run = simulate(program, "GoHome", {"*": 1}, 600, seed=seed)
        w = run.engine.world
        home = np.asarray(w.markers["HomeBase"])
        assert run.done, seed
        assert float(np.hypot(*(w.pos[0] - home))) <= HOME, seed


def test_view_replays_a_trace_with_a_scrubber(page: Any, tmp_path: Path) -> None:
    from hitabc.compiler.pipeline import library_from
    from hitabc.learning.train import train_library
    from hitabc.library.files import save_library

    lib = tmp_path / "formations.json"
    save_library(
        train_library(library_from(str(FORMATIONS)), [ROOT / "specs" / "formations" / "demos"]), lib
    )
    trace = tmp_path / "column.csv"
    result = run_cli(
        "run",
        str(lib),
        "-b",
        "Column",
        "--agents",
        "Mid=3",
        "--steps",
        "600",
        "--trace",
        str(trace),
        "--trace-every",
        "5",
        "-q",
    )
    assert result.exit_code == 0, result.output
    server = Server("view", str(trace))
    try:
        page.goto(server.url)
        wait_for(lambda: canvas_is_drawn(page), what="a drawn canvas")
        scrub = page.locator("#scrubber")
        # The canvas can be drawn before the replay's frames arrive and size the scrubber.
        wait_for(lambda: int(scrub.get_attribute("max") or 0) > 10, what="a sized scrubber")
        last = int(scrub.get_attribute("max"))
        scrub.fill(str(last * 2 // 3))
        page.wait_for_timeout(300)
        ticks = page.locator("#scrub-tick").inner_text()
        assert ticks.startswith("tick ") and int(ticks.split()[1]) > 0
        page.screenshot(path=str(DOCS / "studio-replay.png"))
        assert page.console_errors == []  # type: ignore[attr-defined]
    finally:
        assert server.stop() == 0


def test_a_trained_library_streams_100_agents(page: Any, tmp_path: Path) -> None:
    """--library watches without training; the page reports the frames it gets per second
    (measured, not asserted: the machine may be busy)."""
    from hitabc.compiler.pipeline import library_from
    from hitabc.learning.train import train_library
    from hitabc.library.files import save_library

    lib = tmp_path / "formations.json"
    save_library(
        train_library(library_from(str(FORMATIONS)), [ROOT / "specs" / "formations" / "demos"]), lib
    )
    server = Server("studio", "--library", str(lib), "--scenario", "Column", "--agents", "Mid=98")
    try:
        page.goto(server.url)
        wait_for(lambda: canvas_is_drawn(page), what="a drawn canvas")
        assert page.locator("#buttons-box").is_hidden()
        page.keyboard.press("Space")
        page.wait_for_timeout(3500)
        fps = page.evaluate("window.studio.streamFps")
        assert api(page, server)["frame"]["tick"] > 0
        sys.stderr.write(f"studio: {fps} frames/s streamed with 100 agents\n")
        os.environ["HITABC_STUDIO_FPS"] = str(fps)
        assert page.console_errors == []  # type: ignore[attr-defined]
    finally:
        assert server.stop() == 0
