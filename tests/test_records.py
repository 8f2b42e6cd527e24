"""hitabc.core.records.dataclass makes the same classes as dataclasses.dataclass: the AST
module defined both ways must agree class by class (fields, defaults, constructor, repr,
equality, hashing, immutability, replace, pickling)."""

from __future__ import annotations

import copy
import dataclasses
import inspect
import pickle
import sys
import types
from pathlib import Path
from typing import ClassVar

import pytest

from hitabc.core import records
from hitabc.syntax import ast

AST_SOURCE = Path(ast.__file__).read_text("utf-8")


def _with_dataclasses() -> types.ModuleType:
    """hitabc/syntax/ast.py run again with the standard library's dataclass."""
    text = AST_SOURCE.replace(
        "from hitabc.core.records import dataclass, field",
        "from dataclasses import dataclass, field",
    )
    assert text != AST_SOURCE
    module = types.ModuleType("ast_with_dataclasses")
    sys.modules[module.__name__] = module  # dataclasses looks its module up
    exec(compile(text, "ast_with_dataclasses", "exec"), module.__dict__)
    return module


REFERENCE = _with_dataclasses()
CLASSES = sorted(
    name
    for name, value in vars(ast).items()
    if isinstance(value, type) and value.__module__ == ast.__name__
)


def _arguments(cls: type) -> dict[str, object]:
    """A distinct hashable value for every field."""
    return {f.name: f"{cls.__name__}.{f.name}" for f in dataclasses.fields(cls)}


def test_every_ast_class_is_a_record() -> None:
    assert len(CLASSES) > 30
    for name in CLASSES:
        cls = getattr(ast, name)
        assert dataclasses.is_dataclass(cls) and "__slots__" in vars(cls), name


@pytest.mark.parametrize("name", CLASSES)
def test_same_class_as_dataclasses_makes(name: str) -> None:
    ours, theirs = getattr(ast, name), getattr(REFERENCE, name)
    mine, reference = dataclasses.fields(ours), dataclasses.fields(theirs)
    assert [(f.name, f.type, f.default) for f in mine] == [
        (f.name, f.type, f.default) for f in reference
    ]
    assert [f.default_factory for f in mine] == [f.default_factory for f in reference]
    assert str(inspect.signature(ours)) == str(inspect.signature(theirs))
    assert ours.__match_args__ == theirs.__match_args__
    frozen = theirs.__dataclass_params__.frozen
    args = _arguments(ours)
    a, b = ours(**args), theirs(**args)
    assert repr(a) == repr(b)
    if "__str__" in vars(theirs) and name not in ("TargetExpr", "GroupScope"):
        assert str(a) == str(b)
    assert a == ours(**args) and a != b and a != object()
    required = {f.name: args[f.name] for f in mine if f.default is dataclasses.MISSING}
    if len(required) < len(args):  # the defaults are those of the declaration
        assert repr(ours(**required)) == repr(theirs(**required))
    first = mine[0].name
    changed = dataclasses.replace(a, **{first: "changed"})
    assert getattr(changed, first) == "changed" and changed != a
    assert dataclasses.asdict(a) == dataclasses.asdict(b)
    assert copy.deepcopy(a) == a and pickle.loads(pickle.dumps(a)) == a
    if frozen:
        assert hash(a) == hash(b)
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(a, first, "x")
        with pytest.raises(dataclasses.FrozenInstanceError):
            delattr(a, first)
    else:
        assert ours.__hash__ is None and theirs.__hash__ is None
        setattr(a, first, "x")
        assert getattr(a, first) == "x"
    with pytest.raises((AttributeError, TypeError)):
        object.__setattr__(a, "not_a_field", 1)  # slots: no other attributes


def test_default_factory_gives_each_instance_its_own() -> None:
    s, t = ast.SourceFile("a", 1, ast.Span("a", 1, 1)), ast.SourceFile("a", 1, ast.Span("a", 1, 1))
    s.uses.append(ast.Use("b.hitab", ast.Span("a", 2, 1)))
    assert t.uses == [] and s != t


def test_what_it_does_not_do_it_refuses() -> None:
    with pytest.raises(TypeError, match="follows default"):

        @records.dataclass(frozen=True)
        class Bad:
            a: int = 0
            b: int

    with pytest.raises(TypeError, match="ClassVar"):

        @records.dataclass
        class Bad2:
            a: ClassVar[int] = 0

    with pytest.raises(TypeError, match="may not be"):

        @records.dataclass
        class Bad3:
            self: int


def test_compiled_methods_are_kept_between_runs(tmp_path: Path, monkeypatch) -> None:
    """A second process finds the compiled blocks in the cache folder; a damaged cache file
    is ignored."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("HITABC_NO_CACHE", raising=False)
    cache = records._CodeCache()
    source = "def __init__(self):\n  pass\n"
    code = cache.get(source, "X")
    cache.save()
    again = records._CodeCache()
    assert again.get(source, "X") == code and not again.dirty
    path = again.path()
    path.write_bytes(b"not marshal data")
    damaged = records._CodeCache()
    assert damaged.get(source, "X") == code and damaged.dirty
