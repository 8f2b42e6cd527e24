"""Reuse across controllers (docs/language.md, Reuse): behaviors, joint behaviors and group
features shared by several controllers, named joint members, `entry B on C`, agent types
that extend others, and the `grandparent` target scope seen by a sub-controller's agents."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from hitabc.compiler.pipeline import library_from
from hitabc.library.model import Target
from hitabc.model.check import check
from hitabc.runtime.reference_primitives import closest_ref
from hitabc.runtime.targets import TargetResolver
from hitabc.runtime.world import World

ROBOT = Path(__file__).resolve().parent.parent / "specs" / "formations" / "robot.hitab"

SHARED = f'''hitab 1
use "{ROBOT}"
target Home = marker "Home"
controller A {{ group 0 G: Robot  group 1 H: Robot }}
controller B {{ group 0 H: Robot  group 1 G: Robot  group 2 K: Robot }}
joint Go   on A, B = (G: Stop, H: MoveToward(Home))
joint Halt on A, B = (G: Stop, H: Stop)
group feature Far on A, B = (H, Max, DistanceTo(Home))
behavior Top for A, B {{
    states   Go, Halt
    features Far
    transitions {{
        Start -> Go
        Go    -> Halt when Far < 8
    }}
}}
scenario OnA {{
    entry   Top
    field   100 x 100
    marker  Home at (80, 80)
    place   G 1 in (10, 10) to (30, 30)
    place   H 2 in (10, 10) to (30, 30)
    success distance(H, Home) < 8 hold 5
    steps   2000
}}
scenario OnB {{
    entry   Top on B
    field   100 x 100
    marker  Home at (80, 80)
    place   G 1 in (10, 10) to (30, 30)
    place   H 2 in (10, 10) to (30, 30)
    place   K 1 in (10, 10) to (30, 30)
    success distance(H, Home) < 8 hold 5
    steps   2000
}}
'''


@pytest.fixture()
def shared(tmp_path: Path) -> Path:
    path = tmp_path / "shared.hitab"
    path.write_text(SHARED)
    return path


def test_a_shared_behavior_validates_and_compiles_one_instance_per_controller(
    shared: Path,
) -> None:
    assert check([str(shared)]).diagnostics == []
    lib = library_from(str(shared)).to_json()
    assert lib["behaviors"]["Top"]["owners"] == ["A", "B"]
    assert lib["joints"]["Go"]["controllers"] == ["A", "B"]
    assert lib["joints"]["Go"]["member_groups"] == ["G", "H"]
    assert lib["group_features"]["Far"]["controllers"] == ["A", "B"]
    tops = {i["name"]: i for i in lib["instances"] if i["behavior"] == "Top"}
    assert sorted(tops) == ["Top@A", "Top@B"]
    assert lib["entries"]["Top@A"] == lib["entries"]["Top"] == tops["Top@A"]["id"]
    assert lib["entries"]["Top@B"] == tops["Top@B"]["id"]
    # The members follow each controller's own group order; B's K is not directed.
    go_a = tops["Top@A"]["states"][1]["members"]
    go_b = tops["Top@B"]["states"][1]["members"]
    assert go_b == [go_a[1], go_a[0], None]
    # The group feature reads each controller's H: group 1 of A, group 0 of B.
    assert tops["Top@A"]["features"][0]["groups"] == [1]
    assert tops["Top@B"]["features"][0]["groups"] == [0]
    assert lib["scenarios"]["OnB"]["entry"] == "Top@B"
    assert lib["scenarios"]["OnA"]["entry"] == "Top@A"


@pytest.mark.parametrize("scenario", ["OnA", "OnB"])
def test_a_shared_behavior_runs_on_each_controller(shared: Path, scenario: str) -> None:
    result = run_cli("run", str(shared), "--scenario", scenario, "--seed", "3")
    assert result.exit_code == 0, result.output
    assert f"{scenario}: success after" in result.output


def test_a_shared_behavior_is_trained_once_for_every_owner(shared: Path, tmp_path: Path) -> None:
    """The learned transition function is the behavior's: samples recorded on one
    controller type train the states every owner runs."""
    lib = tmp_path / "lib.json"
    demos = tmp_path / "Top.csv"
    assert run_cli("compile", str(shared), "-o", str(lib)).exit_code == 0
    out = run_cli(
        "demonstrate", str(shared), "-b", "Top", "--scenario", "OnA", "--episodes", "1",
        "--rounds", "1", "--steps", "400", "--seed", "5", "--before", "-o", str(demos),
    )  # fmt: skip
    assert out.exit_code == 0, out.output
    trained = tmp_path / "trained.json"
    out = run_cli("train", str(lib), "--demos", str(demos), "-o", str(trained))
    assert out.exit_code == 0, out.output
    doc = json.loads(trained.read_text())
    assert doc["behaviors"]["Top"]["transitions"]["Go"]["source"] != "authored"
    run = run_cli("run", str(trained), "--scenario", "OnB", "--seed", "3")
    assert run.exit_code == 0, run.output
    assert "OnB: success after" in run.output


def test_an_extended_agent_type_has_its_parents_primitives(tmp_path: Path) -> None:
    path = tmp_path / "extends.hitab"
    path.write_text(
        "hitab 1\n"
        "agent Base { atomic Stop, MoveToward(X) feature DistanceTo(X) }\n"
        "agent Scout extends Base { atomic Forward feature Obstacle }\n"
        'target Home = marker "Home"\n'
        "behavior Go for Base { states MoveToward(Home), Stop features DistanceTo(Home) }\n"
        "behavior Roam for Scout {\n"
        "    states   Go, Forward\n"
        "    features DistanceTo(Home), Obstacle\n"
        "}\n"
    )
    assert check([str(path)]).diagnostics == []
    lib = library_from(str(path)).to_json()
    assert lib["agent_types"]["Scout"] == {
        "atomic": ["Stop", "MoveToward", "Forward"],
        "features": ["DistanceTo", "Obstacle"],
    }


# -- the grandparent scope ----------------------------------------------------------------


def _two_squads() -> World:
    """Controllers 1 and 2 are squads under controller 0; agents 0-1 in squad 1, 2-3 in
    squad 2, agent 4 under a lone top controller 3."""
    w = World.from_arrays(
        [(0, 0), (10, 0), (3, 0), (30, 0), (1, 0)],
        controller=[1, 1, 2, 2, 3],
        group=[0, 0, 0, 0, 0],
    )
    w.ctl_parent = np.array([-1, 0, 0, -1])
    return w


def test_grandparent_finds_the_agents_of_the_sibling_sub_controllers() -> None:
    w = _two_squads()
    idx = np.arange(w.n)
    for rank, want in ((1, [2, 2, 0, 1, -1]), (2, [1, 0, 1, 2, -1])):
        expr = Target("closest", scope="grandparent", rank=rank)
        got = TargetResolver(w).resolve(expr, idx)
        assert got.index.tolist() == want
        assert [closest_ref(w, i, "grandparent", -1, rank) for i in idx] == want
    # `parent` stays within the agent's own squad.
    parent = TargetResolver(w).resolve(Target("closest", scope="parent", rank=1), idx)
    assert parent.index.tolist() == [1, 0, 3, 2, -1]


def test_grandparent_without_a_hierarchy_finds_no_one() -> None:
    w = World.from_arrays([(0, 0), (1, 0)], controller=[0, 0], group=[0, 0])
    got = TargetResolver(w).resolve(Target("closest", scope="grandparent"), np.arange(2))
    assert got.index.tolist() == [-1, -1]
    assert not got.valid.any()


def test_the_tree_names_each_controllers_own_groups() -> None:
    guard = Path(__file__).resolve().parent.parent / "specs" / "guard" / "trained.json"
    watch = run_cli("tree", str(guard), "-b", "Guard@Watch").output.splitlines()
    picket = run_cli("tree", str(guard), "-b", "Guard@Picket").output.splitlines()
    assert watch[1:4] == [
        "├── joint Patrol",
        "│   ├── Guards: Orbit(Camp)",
        "│   └── Scouts: Fetch(X=Post)",
    ]
    assert picket[1:3] == ["├── joint Patrol", "│   ├── Scouts: Fetch(X=Post)"]
    assert "│   └── Guards: Orbit(Camp)" in picket


def test_an_entry_on_a_controller_the_behavior_does_not_run_on_is_e043(tmp_path: Path) -> None:
    guard = Path(__file__).resolve().parent.parent / "specs" / "guard" / "guard.hitab"
    out = run_cli("compile", str(guard), "--entry", "Guard@Nowhere", "-o", str(tmp_path / "x"))
    assert out.exit_code == 1
    assert (
        "error[E043]: 'Guard@Nowhere' is not a behavior that can be compiled as an entry "
        "(it runs on Watch, Picket)" in out.output + out.stderr
    )
    ok = run_cli("compile", str(guard), "--entry", "Guard@Picket", "-o", str(tmp_path / "y"))
    assert ok.exit_code == 0, ok.output
