"""Numeric parameters of primitives (docs/primitives.md, Numeric parameters): number literals
as call arguments, checked against the catalogue, stored in the library as `numbers`, and
passed to the vectorised primitive and its per-agent reference alike."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hitabc.compiler.pipeline import library_from
from hitabc.core.catalog import Catalog, NumberParam, PrimitiveKind
from hitabc.core.errors import RunError
from hitabc.library.files import read_library
from hitabc.model.check import check
from hitabc.runtime import primitives as prim
from hitabc.runtime.engine import Engine
from hitabc.runtime.features import Near
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.reference import ReferenceEngine
from hitabc.runtime.reference_primitives import RefTarget, feature_ref
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.simulate import scenario_of
from hitabc.runtime.targets import Resolved
from hitabc.runtime.world import World
from hitabc.syntax import ast
from hitabc.syntax.parser import parse_source

SPEC = """\
hitab 1
agent Bot {{
    atomic  Stop, MoveToward(X)
    feature DistanceTo(X), Near(X, D)
}}
target Home = marker "Home"
behavior GoHome for Bot {{
    states   MoveToward(Home), Stop
    features Near(Home, {near}), DistanceTo(Home)
    transitions {{
        Start -> MoveToward
        MoveToward -> Stop when Near(Home, {near}) > 0.5
    }}
}}
scenario Walk {{
    entry    GoHome
    field    60 x 60
    marker   Home at (50, 30)
    place    Bot 2 in (4, 25) to (6, 35) line heading 0
    steps    400
}}
"""


def write(tmp_path: Path, text: str, name: str = "spec.hitab") -> str:
    path = tmp_path / name
    path.write_text(text, "utf-8")
    return str(path)


def diagnostics(tmp_path: Path, body: str) -> list[tuple[str, int, int, str]]:
    head = (
        "hitab 1\nagent Bot {\n    atomic  Stop, MoveToward(X)\n    feature Near(X, D)\n}\n"
        'target Home = marker "Home"\n'
    )
    result = check([write(tmp_path, head + textwrap.dedent(body))])
    errors = [d for d in result.diagnostics if d.code.startswith("E")]
    return [(d.code, d.span.line, d.span.col, d.message) for d in errors]


# -- syntax -------------------------------------------------------------------------------


def test_number_arguments_parse_by_position_and_keyword_negative_too() -> None:
    src = parse_source(
        "hitab 1\nbehavior B for Bot {\n    features Near(X, 2.5), Near(X, D: -1), Near(X, 1e-3)\n}\n",
        "x.hitab",
    )
    (decl,) = src.decls
    assert isinstance(decl, ast.BehaviorDecl)
    args = [[(a.key and a.key.text, a.value.text, a.number) for a in f.args] for f in decl.features]
    assert args == [
        [(None, "X", None), (None, "2.5", 2.5)],
        [(None, "X", None), ("D", "-1", -1.0)],
        [(None, "X", None), (None, "0.001", 0.001)],
    ]
    assert [str(f) for f in decl.features] == ["Near(X, 2.5)", "Near(X, D: -1)", "Near(X, 0.001)"]
    # The number's span runs over its sign: line 3, column 39 is the '-'.
    number = decl.features[1].args[1].value
    assert (number.span.line, number.span.col) == (3, 39)


# -- validation ---------------------------------------------------------------------------


def test_a_number_out_of_range_and_numbers_of_the_wrong_kind(tmp_path: Path) -> None:
    got = diagnostics(
        tmp_path,
        """\
        behavior GoHome(X) for Bot {
            states   MoveToward(X), Stop
            features Near(X, -0.5), Near(X, X), Near(3, 1), Near(X, 2, 4)
        }
        behavior Top for Bot {
            states   GoHome(1.5), Stop
            features Near(Home)
        }
        """,
    )
    assert got == [
        ("E047", 9, 22, "parameter 'D' of 'Near' must be at least 0, not -0.5"),
        ("E041", 9, 37, "parameter 'D' of 'Near' takes a number, not 'X'"),
        ("E041", 9, 46, "'3' is a number; parameter 'X' of 'Near' takes a target"),
        ("E017", 9, 53, "'Near' takes 2 argument(s) (X, D), got 3"),
        ("E041", 12, 21, "'1.5' is a number; parameter 'X' of 'GoHome' takes a target"),
    ]


def test_numbers_are_not_passed_through_behavior_parameters(tmp_path: Path) -> None:
    got = diagnostics(
        tmp_path,
        """\
        behavior Stay(X, D) for Bot {
            states   MoveToward(X), Stop
            features Near(X, D)
        }
        """,
    )
    assert got == [("E041", 9, 22, "parameter 'D' of 'Near' takes a number, not 'D'")]


def test_an_agent_type_declares_the_numbers_too(tmp_path: Path) -> None:
    result = check([write(tmp_path, "hitab 1\nagent Bot {\n    feature Near(X)\n}\n")])
    assert [(d.code, d.span.line, d.span.col, d.message) for d in result.diagnostics] == [
        ("E017", 3, 13, "primitive 'Near' takes 2 parameter(s) (X, D), not 1")
    ]


# -- compile and library ------------------------------------------------------------------


def test_the_library_stores_the_numbers_with_the_feature(tmp_path: Path) -> None:
    lib = library_from(write(tmp_path, SPEC.format(near=2.5)))
    (inst,) = lib.instances
    near, distance = inst.features
    assert (near.label, near.primitive, near.targets, near.numbers) == (
        "Near(Home, 2.5)",
        "Near",
        ("Home",),
        (2.5,),
    )
    assert distance.numbers is None and "numbers" not in distance.to_json()
    assert near.to_json()["numbers"] == [2.5]
    assert all("numbers" not in s.to_json() for s in inst.states)
    # Written and read back through the schema.
    out = tmp_path / "lib.json"
    out.write_text(json.dumps(lib.to_json()), "utf-8")
    assert read_library(str(out)).instances[0].features[0].numbers == (2.5,)


def test_an_omitted_number_takes_its_default(tmp_path: Path) -> None:
    lib = library_from(write(tmp_path, SPEC.format(near=3).replace("Near(Home, 3)", "Near(Home)")))
    assert lib.instances[0].features[0].numbers == (5.0,)


def test_a_library_with_numbers_of_the_wrong_type_is_refused(tmp_path: Path) -> None:
    doc = library_from(write(tmp_path, SPEC.format(near=2))).to_json()
    doc["instances"][0]["features"][0]["numbers"] = ["far"]
    out = tmp_path / "bad.json"
    out.write_text(json.dumps(doc), "utf-8")
    with pytest.raises(Exception, match="numbers"):
        read_library(str(out))


# -- runtime ------------------------------------------------------------------------------


def _run(program: RuntimeProgram, reference: bool = False) -> Engine | ReferenceEngine:
    sc = scenario_of(program, "Walk")
    world = build_scenario(program, "GoHome", {}, np.random.default_rng(0), scenario=sc)
    engine: Engine | ReferenceEngine = (ReferenceEngine if reference else Engine)(program, world)
    for _ in range(300):
        engine.step()
    return engine


@pytest.mark.parametrize("near", [3, 15])
def test_the_number_changes_where_the_agents_stop(tmp_path: Path, near: float) -> None:
    program = RuntimeProgram(library_from(write(tmp_path, SPEC.format(near=near))))
    engine = _run(program)
    gap = np.hypot(*(engine.world.pos - np.array([50.0, 30.0])).T)
    # Each stops on the tick it comes within `near` of Home: just inside it.
    assert np.all(gap < near) and np.all(gap > near - 1.0), gap


def test_the_engines_agree_on_a_number_argument(tmp_path: Path) -> None:
    program = RuntimeProgram(library_from(write(tmp_path, SPEC.format(near=7.5))))
    sc = scenario_of(program, "Walk")
    fast = Engine(
        program, build_scenario(program, "GoHome", {}, np.random.default_rng(1), scenario=sc)
    )
    ref = ReferenceEngine(
        program, build_scenario(program, "GoHome", {}, np.random.default_rng(1), scenario=sc)
    )
    for tick in range(200):
        fast.step()
        ref.step()
        assert np.abs(fast.world.pos - ref.world.pos).max() <= 1e-9, tick


def test_near_agrees_with_its_reference() -> None:
    world = World.from_arrays([[0.0, 0.0], [3.0, 4.0], [10.0, 0.0]])
    idx = np.arange(3)
    home = Resolved(np.zeros((3, 2)), np.zeros(3), np.array([True, True, False]), np.full(3, -1))
    for d in (0.0, 5.0, 5.0001, 20.0):
        got = Near(world, idx, home, d)
        want = [
            feature_ref(
                "Near", world, i, RefTarget(0.0, 0.0, 0.0, bool(home.valid[i]), -1), numbers=(d,)
            )
            for i in idx
        ]
        assert got.tolist() == want
    assert Near(world, idx, home, 5.0001).tolist() == [1.0, 1.0, 0.0]  # the last: missing


# -- user primitives ----------------------------------------------------------------------


def test_a_user_primitive_declares_numbers(tmp_path: Path) -> None:
    def above(world: World, idx: np.ndarray, level: float = 0.0) -> np.ndarray:
        return (world.pos[idx, 1] > level).astype(np.float64)

    spec = prim.register_feature(
        "Above", (), above, "1 above a level.", "0 or 1", numbers=(NumberParam("L", 0, 100),)
    )
    try:
        assert spec.all_params == ("L",) and spec.kind is PrimitiveKind.FEATURE
        catalog = prim.catalog_with_user_primitives()
        text = (
            "hitab 1\nagent Bot {\n    atomic Stop\n    feature Above(L)\n}\n"
            "behavior B for Bot {\n    states Stop\n    features Above(20), Above(L: 200), Above\n}\n"
        )
        result = check([write(tmp_path, text)], catalog)
        assert [(d.code, d.span.line, d.span.col) for d in result.diagnostics] == [
            ("E047", 8, 34),
            ("E017", 8, 40),
        ]
        with pytest.raises(RunError, match="out of its range"):
            prim.register_feature("Bad", (), above, numbers=(NumberParam("L", 0, 1, 5),))
        with pytest.raises(RunError, match="used twice"):
            prim.register_feature("Bad", ("L",), above, numbers=(NumberParam("L"),))
        assert "Bad" not in prim.FEATURES
    finally:
        prim.unregister("Above")
    assert Catalog.builtin().get("Near") is not None


CREEP = """\
hitab 1
agent Bot {{
    atomic  Stop, Creep(X, F)
    feature DistanceTo(X)
}}
target Home = marker "Home"
behavior Go for Bot {{
    states   Creep(Home, {fraction}), Stop
    features DistanceTo(Home)
    transitions {{ Start -> Creep }}
}}
scenario Walk {{
    entry    Go
    field    60 x 60
    marker   Home at (50, 30)
    place    Bot 1 in (4, 25) to (6, 35) line heading 0
    steps    40
}}
"""


@pytest.mark.parametrize(("fraction", "x"), [("0.2", "9.0"), ("F: 1", "25.0")])
def test_the_documented_user_primitive_takes_its_number_from_the_command_line(
    tmp_path: Path, fraction: str, x: str
) -> None:
    from click.testing import CliRunner

    from hitabc.cli import cli

    doc = (Path(__file__).parent.parent / "docs" / "primitives.md").read_text()
    code = doc.split("```python\n# my_primitives.py\n", 1)[1].split("```", 1)[0]
    module = tmp_path / "my_primitives.py"
    module.write_text(code)
    spec = write(tmp_path, CREEP.format(fraction=fraction))
    trace = tmp_path / "trace.csv"
    args = ["run", spec, "--primitives", str(module), "--scenario", "Walk", "--trace", str(trace)]
    try:
        result = CliRunner().invoke(cli, args)
        # The scenario has no success test: the run ends at its step limit, a failure (1).
        assert "Walk: failure after 40 ticks" in result.output and result.exit_code == 1
        # Creep moves at F of full speed (0.5 a tick): from x = 5, 40 ticks.
        assert trace.read_text().splitlines()[-1].split(",")[6] == x
        prim.unregister("DistanceToWall")
        prim.unregister("Creep")
        bad = write(tmp_path, CREEP.format(fraction="2"), "bad.hitab")
        result = CliRunner().invoke(cli, ["validate", bad, "--primitives", str(module)])
        assert result.exit_code == 1
        assert "bad.hitab:8:26: error[E047]: parameter 'F' of 'Creep' must be at most 1" in (
            result.output
        )
    finally:
        for name in ("DistanceToWall", "Creep"):
            if name in prim.USER_SPECS:
                prim.unregister(name)


def test_move_toward_at_scales_move_toward_and_agrees_with_its_reference() -> None:
    from hitabc.runtime.actions import MoveToward, MoveTowardAt
    from hitabc.runtime.reference_primitives import action_ref

    world = World.from_arrays([[10.0, 10.0], [30.0, 12.0], [50.0, 50.0]], heading=[0.0, 2.0, 1.0])
    idx, entered = np.arange(3), np.zeros(3, bool)
    goal = Resolved(
        np.tile([40.0, 10.0], (3, 1)), np.zeros(3), np.array([True, True, False]), np.full(3, -1)
    )
    full, turn = MoveToward(world, idx, entered, goal)
    for s in (0.0, 0.3, 1.0):
        speed, turn_at = MoveTowardAt(world, idx, entered, goal, s)
        np.testing.assert_array_equal(speed, full * s)
        np.testing.assert_array_equal(turn_at, turn)
        for i in idx:
            target = RefTarget(40.0, 10.0, 0.0, bool(goal.valid[i]), -1)
            want = action_ref("MoveTowardAt", world, int(i), False, target, numbers=(s,))
            assert (speed[i], turn_at[i]) == pytest.approx(want, abs=1e-12)
    assert full[0] > 0.0 and full[2] == 0.0  # the last: its target is missing
