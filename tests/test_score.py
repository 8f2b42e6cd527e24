"""`hitabc score`: held-out demonstrations replayed through a library's transitions."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hitabc.cli import cli
from hitabc.compiler import compile_program
from hitabc.learning.score import score_library
from hitabc.learning.train import train_library
from hitabc.model.check import load_valid

ROOT = Path(__file__).resolve().parents[1]
FORMATIONS = ROOT / "specs" / "formations"
DEMOS = FORMATIONS / "demos"
HELDOUT = FORMATIONS / "heldout"


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    lib = compile_program(load_valid([str(FORMATIONS / "formations.hitab")]).program)
    out = tmp_path_factory.mktemp("score") / "trained.json"
    from hitabc.library import save_library

    save_library(train_library(lib, [DEMOS]), out)
    return out


def test_heldout_sessions_are_fresh() -> None:
    """The held-out files cover every shipped demonstration's behavior and share no seed:
    their first samples differ from the training demonstrations' first samples."""
    shipped = sorted(p.name for p in DEMOS.glob("*.csv"))
    assert sorted(p.name for p in HELDOUT.glob("*.csv")) == shipped
    for name in shipped:
        train_rows = (DEMOS / name).read_text().splitlines()[1:4]
        held_rows = (HELDOUT / name).read_text().splitlines()[1:4]
        assert train_rows != held_rows, name


def test_trained_library_reproduces_heldout_demonstrations(trained: Path) -> None:
    """Issue 5's bar: at least 95% of the held-out samples, and of the held-out switches to
    another state, come out as the trainer demonstrated them."""
    from hitabc.library import load_library

    result = score_library(load_library(trained), [HELDOUT])
    assert result.total > 500
    assert result.accuracy >= 0.95, result.by_behavior()
    assert result.switches > 300
    assert result.switches_right / result.switches >= 0.95
    # Every learned behavior of the four formations is scored, each by a trained function.
    behaviors = result.by_behavior()
    assert {
        "SpreadBetween",
        "FormCol",
        "FormRow",
        "FormEchL",
        "FormEchR",
        "FormLine",
        "FaceAwayFrom",
        "LineAssoc",
        "GotoAvoid",
        "AlignFront",
    } <= set(behaviors)
    assert {s.source for s in result.states} == {"trained"}


def test_trainer_rules_reproduce_their_own_sessions() -> None:
    """The held-out sessions were recorded in training mode: the scripted trainer's rules
    drove, so replaying them through those rules reproduces every sample."""
    lib = compile_program(load_valid([str(FORMATIONS / "trainer" / "formations.hitab")]).program)
    result = score_library(lib, [HELDOUT])
    assert (result.right, result.switches_right) == (result.total, result.switches)


def test_untrained_library_only_stays(tmp_path: Path) -> None:
    """A library that was never trained keeps every state: it reproduces the continuations
    and none of the switches to another state."""
    lib = compile_program(load_valid([str(FORMATIONS / "formations.hitab")]).program)
    result = score_library(lib, [HELDOUT / "GotoAvoid.csv"])
    assert result.switches > 0 and result.switches_right == 0
    assert {s.source for s in result.states} == {"learn"}


def test_cli_table_misses_and_threshold(trained: Path) -> None:
    runner = CliRunner()
    ok = runner.invoke(cli, ["score", str(trained), "--demos", str(HELDOUT / "GotoAvoid.csv")])
    assert ok.exit_code == 0, ok.output
    assert ok.output.splitlines()[0].split() == [
        "behavior",
        "state",
        "source",
        "samples",
        "reproduced",
    ]
    assert "overall: 48 of 48 samples reproduced (100.0%)" in ok.output
    # A demonstration that contradicts the learned threshold: GotoAvoid's trainer stops
    # within 1.6 of the goal; this one claims Done at 9.0.
    bad = tmp_path_csv(trained.parent, "GotoAvoid,0,0,0,MoveToward,Done,switch,9.0\n")
    out = runner.invoke(
        cli, ["score", str(trained), "--demos", str(bad), "--misses", "--min-accuracy", "0.5"]
    )
    assert out.exit_code == 1
    assert f"    {bad}:2: MoveToward -> Done (switch), predicted MoveToward" in out.output
    assert "accuracy 0.0% is below --min-accuracy 50.0%" in out.output


def test_cli_json(trained: Path) -> None:
    out = CliRunner().invoke(
        cli, ["score", str(trained), "--demos", str(HELDOUT / "AlignFront.csv"), "--json"]
    )
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    assert data["total"] == sum(s["total"] for s in data["states"])
    assert set(data["behaviors"]) == {"AlignFront"}
    assert all(s["misses"] == [] for s in data["states"] if s["accuracy"] == 1.0)


def test_cli_bad_demos(trained: Path) -> None:
    runner = CliRunner()
    missing = runner.invoke(cli, ["score", str(trained), "--demos", "no/such/dir"])
    assert missing.exit_code == 1
    assert "no/such/dir: error[E006]: no such file or directory" in missing.output
    wrong = tmp_path_csv(
        trained.parent, "GotoAvoid,0,0,0,Flying,Done,switch,9.0\n", name="wrong.csv"
    )
    out = runner.invoke(cli, ["score", str(trained), "--demos", str(wrong)])
    assert out.exit_code == 1
    assert "E064" in out.output and "Traceback" not in out.output
    header_only = tmp_path_csv(trained.parent, "", name="empty.csv")
    out = runner.invoke(cli, ["score", str(trained), "--demos", str(header_only)])
    assert out.exit_code == 1 and "Traceback" not in out.output


def tmp_path_csv(where: Path, rows: str, name: str = "probe.csv") -> Path:
    path = where / name
    path.write_text("behavior,episode,step,agent,state,next_state,kind,DistanceTo(X)\n" + rows)
    return path
