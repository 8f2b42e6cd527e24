"""The learners: exported trees and kNN predict exactly as scikit-learn does, angles are
learned across the wrap, constants, and corrupt slots are refused."""

from __future__ import annotations

import copy
import json
import re
import time

import numpy as np
import pytest
from conftest import ROOT
from sklearn.neighbors import KNeighborsClassifier
from sklearn.tree import DecisionTreeClassifier

from hitabc.learning.learners import (
    LearnOptions,
    export_tree,
    fit_slot,
    input_spec,
)
from hitabc.library.model import Input, Slot
from hitabc.runtime.learned import predictor_from_slot, transform_inputs

STATES = ["Start", "A", "B", "C", "Done"]


def tree_slot(model: DecisionTreeClassifier, n_inputs: int, n_classes: int) -> dict:
    return {
        "source": "trained",
        "learner": "tree",
        "classes": STATES[:n_classes],
        "inputs": [{"feature": i, "transform": "identity"} for i in range(n_inputs)],
        "samples": 0,
        "options": {},
        **export_tree(model),
    }


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exported_tree_predicts_as_sklearn(seed: int) -> None:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(300, 4)) * [1.0, 10.0, 0.01, 1000.0]
    y = (X[:, 0] > 0).astype(int) + (X[:, 1] * X[:, 2] > 0) + (X[:, 3] > 500)
    model = DecisionTreeClassifier(criterion="entropy", random_state=seed).fit(X, y)
    predict = predictor_from_slot(Slot.from_json(json.loads(json.dumps(tree_slot(model, 4, 4)))))
    # Fresh points, the training points, and points exactly on every threshold.
    test = np.vstack([rng.normal(size=(5000, 4)) * [1.0, 10.0, 0.01, 1000.0], X])
    on_split = np.repeat(test[:1], model.tree_.node_count, axis=0)
    inner = model.tree_.feature >= 0
    on_split[inner, model.tree_.feature[inner]] = model.tree_.threshold[inner]
    test = np.vstack([test, on_split])
    np.testing.assert_array_equal(predict(test), model.predict(test))


@pytest.mark.parametrize("k", [1, 3, 5])
def test_knn_predicts_as_sklearn(k: int) -> None:
    rng = np.random.default_rng(k)
    X = rng.normal(size=(200, 3)) * [1.0, 50.0, 0.1] + [0.0, 10.0, 0.0]
    y = ["A" if a + b / 50 > 0.2 else ("B" if c > 0 else "C") for a, b, c in X]
    slot = fit_slot(X, y, STATES, ["number"] * 3, "knn", LearnOptions(k=k))
    Z = (X - X.mean(axis=0)) / X.std(axis=0)
    labels = np.array([slot["classes"].index(s) for s in y])
    ref = KNeighborsClassifier(n_neighbors=k, algorithm="brute").fit(Z, labels)
    test = rng.normal(size=(3000, 3)) * [1.0, 50.0, 0.1] + [0.0, 10.0, 0.0]
    got = predictor_from_slot(Slot.from_json(json.loads(json.dumps(slot))))(test)
    np.testing.assert_array_equal(got, ref.predict((test - X.mean(axis=0)) / X.std(axis=0)))


def test_fit_slot_orders_classes_by_state_and_predicts_its_samples() -> None:
    X = np.array([[5.0], [4.0], [0.5], [0.2], [3.0]])
    y = ["Done", "Done", "A", "A", "Done"]
    slot = fit_slot(X, y, STATES, ["number"])
    assert slot["classes"] == ["A", "Done"] and slot["learner"] == "tree"
    assert slot["samples"] == 5 and slot["inputs"] == [{"feature": 0, "transform": "identity"}]
    got = predictor_from_slot(Slot.from_json(slot))(X)
    assert [slot["classes"][i] for i in got] == y


def test_one_next_state_is_a_constant() -> None:
    slot = fit_slot(np.ones((4, 2)), ["B"] * 4, STATES, ["number", "flag"])
    assert slot["learner"] == "constant" and slot["classes"] == ["B"] and slot["options"] == {}
    np.testing.assert_array_equal(
        predictor_from_slot(Slot.from_json(slot))(np.zeros((3, 2))), [0, 0, 0]
    )


def test_no_features_learns_the_most_frequent_next_state() -> None:
    slot = fit_slot(np.zeros((5, 0)), ["B", "A", "B", "A", "B"], STATES, [])
    assert slot["learner"] == "constant" and slot["classes"] == ["B"]


def test_angle_features_enter_knn_as_cos_and_sin() -> None:
    assert input_spec(["number", "angle", "flag"]) == [
        {"feature": 0, "transform": "identity"},
        {"feature": 1, "transform": "cos"},
        {"feature": 1, "transform": "sin"},
        {"feature": 2, "transform": "identity"},
    ]
    inputs = [Input.from_json(i) for i in input_spec(["number", "angle", "flag"])]
    Z = transform_inputs(np.array([[2.0, 90.0, 1.0]]), inputs)
    np.testing.assert_allclose(Z, [[2.0, 0.0, 1.0, 1.0]], atol=1e-12)


def test_angle_features_enter_a_tree_as_signed_degrees_and_a_turn() -> None:
    spec = input_spec(["angle"], learner="tree")
    assert spec == [
        {"feature": 0, "transform": "identity"},
        {"feature": 0, "transform": "turn"},
    ]
    Z = transform_inputs(np.array([[-90.0], [180.0], [45.0]]), [Input.from_json(i) for i in spec])
    np.testing.assert_allclose(Z, [[-90.0, 270.0], [180.0, 180.0], [45.0, 45.0]])


def behind(a: np.ndarray) -> list[str]:
    return ["B" if abs(v) > 170 else "A" for v in a]


def test_angle_wrap_is_learned_where_a_raw_angle_tree_fails() -> None:
    """The class flips at |angle| > 170, a region straddling the wrap at +-180: two splits on
    the turn (170 < turn < 190), where one tree on the raw angle alone needs them on two
    sides of its line."""
    rng = np.random.default_rng(3)
    train = rng.uniform(-180, 180, size=(200, 1))
    train = np.vstack([train, [[175.0], [-176.0]]])
    test = np.concatenate([rng.uniform(-180, 180, 2000), [179.9, -179.9, 180.0, 171, -171]])
    truth = behind(test)
    slot = fit_slot(
        train, behind(train[:, 0]), STATES, ["angle"], options=LearnOptions(max_depth=2)
    )
    ours = [slot["classes"][i] for i in predictor_from_slot(Slot.from_json(slot))(test[:, None])]
    raw = DecisionTreeClassifier(criterion="entropy", max_depth=1, random_state=0)
    raw.fit(train, behind(train[:, 0]))
    raw_pred = raw.predict(test[:, None])
    # exact across the wrap; the boundaries fall between the samples nearest +-170
    assert all(o == t for o, t, v in zip(ours, truth, test, strict=True) if abs(abs(v) - 170) > 3)
    assert ours[-5:-2] == ["B", "B", "B"]
    wrong = [t for t, p, v in zip(truth, raw_pred, test, strict=True) if t != p and abs(v) > 170]
    assert wrong, "a one-split tree on the raw angle cannot hold both sides of the wrap"


def test_a_tree_sees_the_side_of_an_angle() -> None:
    """An echelon's Tail stops at +135; the trainer showed it circling on at -140, the
    mirror side. A tree on the cosine and sine splits first on the cosine (one split holds
    every sample) and stops at -135 too, which is |a| = 135 again; each split of ours is one
    arc with its side, so -135 keeps circling."""
    train = np.array([[100.0], [120.0], [130.0], [132.0], [-140.0], [134.0], [136.0]])
    nxt = ["A", "A", "A", "A", "A", "B", "B"]
    slot = fit_slot(train, nxt, STATES, ["angle"])
    test = np.array([[135.0], [-135.0], [-134.0], [90.0]])
    assert [slot["classes"][i] for i in predictor_from_slot(Slot.from_json(slot))(test)] == [
        "B",
        "A",
        "A",
        "A",
    ]
    rad = np.radians(train[:, 0])
    trig = DecisionTreeClassifier(criterion="entropy", random_state=0)
    trig.fit(np.column_stack([np.cos(rad), np.sin(rad)]), nxt)
    q = np.radians(test[:, 0])
    assert list(trig.predict(np.column_stack([np.cos(q), np.sin(q)])))[:2] == ["B", "B"]


def test_pruning_as_c45_removes_splits_that_do_not_pay() -> None:
    """C4.5's error-based pruning at confidence 0.25: a noisy threshold keeps its one split,
    the leaves that fit the noise go."""
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 10, size=(200, 1))
    y = np.where(X[:, 0] > 5, "B", "A")
    flip = rng.random(200) < 0.1
    y = list(np.where(flip, np.where(y == "A", "B", "A"), y))
    full = fit_slot(X, y, STATES, ["number"])
    pruned = fit_slot(X, y, STATES, ["number"], options=LearnOptions(prune=0.25))
    assert len(pruned["children_left"]) < len(full["children_left"]) // 2
    assert pruned["options"]["prune"] == 0.25
    test = np.array([[1.0], [4.0], [6.0], [9.0]])
    assert [pruned["classes"][i] for i in predictor_from_slot(Slot.from_json(pruned))(test)] == [
        "A",
        "A",
        "B",
        "B",
    ]
    # every node of the pruned arrays is reachable from the root, leaves marked as leaves
    left, right = pruned["children_left"], pruned["children_right"]
    reached = {0}
    for node in range(len(left)):
        if node in reached and left[node] >= 0:
            reached |= {left[node], right[node]}
    assert reached == set(range(len(left)))
    assert all(pruned["feature"][n] == -1 for n in range(len(left)) if left[n] < 0)


def test_c45_error_is_quinlans_upper_limit() -> None:
    from hitabc.learning.learners import c45_error

    assert c45_error(0, 6, 0.25) == pytest.approx(6 * 0.206, abs=0.01)  # C4.5's own example
    assert c45_error(1, 16, 0.25) == pytest.approx(16 * 0.157, abs=0.05)
    assert c45_error(3, 3, 0.25) == 3.0


def test_training_is_deterministic() -> None:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 2))
    y = ["A" if a > b else "B" for a, b in X]
    first = fit_slot(X, y, STATES, ["number", "number"], seed=4)
    assert json.dumps(first) == json.dumps(fit_slot(X, y, STATES, ["number", "number"], seed=4))


def test_predictor_handles_no_rows() -> None:
    slot = fit_slot(np.array([[0.0], [1.0]]), ["A", "B"], STATES, ["number"])
    assert predictor_from_slot(Slot.from_json(slot))(np.zeros((0, 1))).shape == (0,)


def test_predictor_is_vectorised() -> None:
    rng = np.random.default_rng(1)
    X = rng.normal(size=(400, 3))
    y = ["A" if a > 0 else ("B" if b > c else "C") for a, b, c in X]
    predict = predictor_from_slot(
        Slot.from_json(fit_slot(X, y, STATES, ["number", "angle", "number"]))
    )
    many = rng.normal(size=(200_000, 3))
    start = time.process_time()
    predict(many)
    assert time.process_time() - start < 2.0  # a per-row Python loop takes far longer


def good_tree() -> dict:
    X = np.array([[0.0], [1.0], [2.0], [3.0]])
    return fit_slot(X, ["A", "B", "A", "B"], STATES, ["number"])


@pytest.mark.parametrize(
    "corrupt",
    [
        lambda s: s.update(children_left=[0, -1, -1, -1, -1, -1, -1][: len(s["children_left"])]),
        lambda s: s.update(feature=[5] * len(s["feature"])),
        lambda s: s.update(node_class=[9] * len(s["node_class"])),
        lambda s: s.update(threshold=[float("nan")] * len(s["threshold"])),
        lambda s: s.update(children_right=s["children_right"][:-1]),
        lambda s: s.update(children_left=[1.5] * len(s["children_left"])),
        lambda s: s.update(inputs=[{"feature": 0, "transform": "tan"}]),
        lambda s: s.update(learner="forest"),
        lambda s: s.update(source="learn"),
        lambda s: s.update(classes=[]),
    ],
)
def test_corrupt_tree_slots_are_refused(corrupt) -> None:  # noqa: ANN001
    slot = copy.deepcopy(good_tree())
    corrupt(slot)
    with pytest.raises(ValueError):
        predictor_from_slot(Slot.from_json(slot))


def test_corrupt_knn_slots_are_refused() -> None:
    slot = fit_slot(
        np.array([[0.0], [1.0], [2.0]]),
        ["A", "B", "A"],
        STATES,
        ["number"],
        "knn",
        LearnOptions(k=5),
    )
    assert slot["k"] == 3 and slot["options"] == {"k": 5}
    for key, value in [
        ("k", 4),
        ("labels", [0, 1, 7]),
        ("points", [[0.0], [1.0]]),
        ("scale", [0.0]),
    ]:
        bad = {**slot, key: value}
        with pytest.raises(ValueError):
            predictor_from_slot(Slot.from_json(bad))


def test_bad_options_are_refused() -> None:
    for options in (LearnOptions(max_depth=0), LearnOptions(min_samples_leaf=0), LearnOptions(k=0)):
        with pytest.raises(ValueError):
            fit_slot(np.zeros((2, 1)), ["A", "B"], STATES, ["number"], options=options)
    with pytest.raises(ValueError):
        fit_slot(np.zeros((2, 1)), ["A", "B"], STATES, ["number"], learner="svm")
    with pytest.raises(ValueError):
        fit_slot(np.array([[0.0], [np.nan]]), ["A", "B"], STATES, ["number"])
    with pytest.raises(ValueError):
        fit_slot(np.zeros((2, 2)), ["A", "B"], STATES, ["number"])


def test_the_documented_slot_is_valid() -> None:
    text = (ROOT / "docs" / "learning.md").read_text(encoding="utf-8")
    block = re.search(r"```json\n(\{\n  \"source\": \"trained\".*?)```", text, re.S)
    assert block is not None
    slot = json.loads(block.group(1))
    got = predictor_from_slot(Slot.from_json(slot))(np.array([[8.52], [0.97], [2.98], [2.99]]))
    assert [slot["classes"][i] for i in got] == ["MoveToward", "Done", "Done", "MoveToward"]
