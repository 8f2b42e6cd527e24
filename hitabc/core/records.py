"""A cheaper `dataclasses.dataclass` for the many small record classes read at start-up.

`dataclasses.dataclass` compiles five or six functions per class, one at a time, and builds
a signature for every class without a docstring: about a millisecond a class, 40 ms for the
AST's 39 node classes, a sixth of what `hitabc validate` spends. This decorator makes the same
class from the same declaration (annotated fields, defaults, `field(default_factory=...)`)
with one compiled block per class, and gives it `__slots__`.

What the classes get, as dataclasses give it: `__init__` with the fields in order,
`__repr__`, `__eq__` on (class, fields), `__match_args__`, and `__dataclass_fields__` (so
`dataclasses.fields`, `replace`, `asdict` and `is_dataclass` work on them). Frozen classes
also get `__hash__` on the fields and refuse assignment (`FrozenInstanceError`); mutable ones
are unhashable. Only `frozen` is accepted as an option; a declaration that needs more (order,
kw_only, init=False fields, ClassVar, inheritance from another record) raises TypeError here
rather than behaving differently. For type checkers the modules that use it import
`dataclasses.dataclass` under TYPE_CHECKING: the two must agree, which
tests/test_records.py checks class by class.
"""

from __future__ import annotations

import atexit
import dataclasses
import marshal
import sys
from collections.abc import Callable
from types import CodeType
from typing import Any, TypeVar

from hitabc.core.cache import cache_folder, write_atomically

T = TypeVar("T", bound=type)

field = dataclasses.field
FrozenInstanceError = dataclasses.FrozenInstanceError
_MISSING = dataclasses.MISSING


class _Factory:
    """The default of a field with a default factory, as signatures show it."""

    def __repr__(self) -> str:
        return "<factory>"


_FACTORY = _Factory()


def dataclass(cls: T | None = None, /, *, frozen: bool = False) -> Any:
    """`@dataclass` or `@dataclass(frozen=True)`, as `dataclasses.dataclass` spells it."""

    def wrap(c: T) -> T:
        return _make(c, frozen)

    return wrap if cls is None else wrap(cls)


def _declared(cls: type) -> list[tuple[str, str, Any, Any]]:
    """(name, annotation, default, default factory) of each field, in declaration order."""
    if any(hasattr(b, "__dataclass_fields__") for b in cls.__mro__[1:]):
        raise TypeError(f"{cls.__name__}: records do not inherit fields")
    out = []
    for name, annotation in cls.__dict__.get("__annotations__", {}).items():
        if name.startswith("_") or name in ("self", "other"):
            raise TypeError(f"{cls.__name__}.{name}: a field name may not be {name!r}")
        text = annotation if isinstance(annotation, str) else repr(annotation)
        if "ClassVar" in text or "InitVar" in text:
            raise TypeError(f"{cls.__name__}.{name}: ClassVar and InitVar are not supported")
        value = cls.__dict__.get(name, _MISSING)
        default: Any = value
        factory: Any = _MISSING
        if isinstance(value, dataclasses.Field):
            if not value.init or value.kw_only is True or not value.compare:
                raise TypeError(f"{cls.__name__}.{name}: only default and default_factory")
            default, factory = value.default, value.default_factory
        out.append((name, text, default, factory))
    return out


def _source(cls: type, fields: list[tuple[str, str, Any, Any]], frozen: bool) -> str:
    """The methods of one class as one block of Python source."""
    names = [f[0] for f in fields]
    params, body = ["self"], []
    seen_default = False
    for name, _, default, factory in fields:
        if default is _MISSING and factory is _MISSING:
            if seen_default:
                raise TypeError(f"non-default argument {name!r} follows default argument")
            params.append(name)
        elif default is not _MISSING:
            params.append(f"{name}=_d_{name}")
        else:
            params.append(f"{name}=_FACTORY")
        seen_default = seen_default or default is not _MISSING or factory is not _MISSING
        value = (
            f"_f_{name}() if {name} is _FACTORY else {name}" if factory is not _MISSING else name
        )
        body.append(f"  _set(self, {name!r}, {value})" if frozen else f"  self.{name} = {value}")
    mine = "(" + "".join(f"self.{n}," for n in names) + ")"
    theirs = "(" + "".join(f"other.{n}," for n in names) + ")"
    shown = ", ".join(f"{n}={{self.{n}!r}}" for n in names)
    lines = [
        f"def __init__({', '.join(params)}):",
        *(body or ["  pass"]),
        "def __repr__(self):",
        f"  return f'{{self.__class__.__qualname__}}({shown})'",
        "def __eq__(self, other):",
        "  if other.__class__ is self.__class__:",
        f"    return {mine} == {theirs}",
        "  return NotImplemented",
    ]
    if frozen:
        lines += [
            "def __hash__(self):",
            f"  return hash({mine})",
            "def __setattr__(self, name, value):",
            "  raise FrozenInstanceError(f'cannot assign to field {name!r}')",
            "def __delattr__(self, name):",
            "  raise FrozenInstanceError(f'cannot delete field {name!r}')",
            "def __getstate__(self):",
            f"  return {mine}",
            "def __setstate__(self, state):",
            f"  for name, value in zip({tuple(names)!r}, state):",
            "    _set(self, name, value)",
        ]
    return "\n".join(lines) + "\n"


def _make(cls: T, frozen: bool) -> T:
    fields = _declared(cls)
    scope: dict[str, Any] = {
        "_FACTORY": _FACTORY,
        "_set": object.__setattr__,
        "FrozenInstanceError": FrozenInstanceError,
    }
    for name, _, default, factory in fields:
        scope[f"_d_{name}"] = default
        scope[f"_f_{name}"] = factory
    exec(_compiled(_source(cls, fields, frozen), cls.__qualname__), scope)
    namespace = {k: v for k, v in cls.__dict__.items() if k not in ("__dict__", "__weakref__")}
    for name, *_ in fields:
        namespace.pop(name, None)
    if namespace.get("__hash__", 0) is None and "__eq__" in namespace:
        del namespace["__hash__"]  # set by Python for a class body with __eq__, not by hand
    methods = ["__init__", "__repr__", "__eq__"]
    methods += ["__hash__", "__setattr__", "__delattr__", "__getstate__", "__setstate__"]
    scope["__init__"].__annotations__ = {f[0]: f[1] for f in fields} | {"return": None}
    for method in methods:
        if method in scope:
            function: Callable[..., Any] = scope[method]
            function.__qualname__ = f"{cls.__qualname__}.{method}"
            namespace.setdefault(method, function)
    if not frozen:
        namespace.setdefault("__hash__", None)
    namespace["__slots__"] = tuple(f[0] for f in fields)
    namespace["__match_args__"] = tuple(f[0] for f in fields)
    namespace["__dataclass_fields__"] = _fields(fields)
    made = type(cls)(cls.__name__, cls.__bases__, namespace)
    made.__qualname__ = cls.__qualname__
    return made


def _fields(fields: list[tuple[str, str, Any, Any]]) -> dict[str, dataclasses.Field[Any]]:
    """`dataclasses.Field`s as `dataclasses.fields` and `replace` read them."""
    out: dict[str, dataclasses.Field[Any]] = {}
    for name, annotation, default, factory in fields:
        f: dataclasses.Field[Any] = dataclasses.field(default=default, default_factory=factory)
        f.name, f.type = name, annotation
        f._field_type = dataclasses._FIELD  # type: ignore[attr-defined,unused-ignore]
        out[name] = f
    return out


class _CodeCache:
    """Compiled method blocks by their source, kept in the cache folder between runs like
    the interpreter's own .pyc files (one file per interpreter version). Compiling is what
    costs (about a millisecond a class); loading them all back is a fraction of one."""

    def __init__(self) -> None:
        self.codes: dict[str, CodeType] | None = None
        self.used: set[str] = set()
        self.dirty = False

    def path(self) -> Any:
        folder = cache_folder()
        return folder / f"records-{sys.implementation.cache_tag}.marshal" if folder else None

    def load(self) -> dict[str, CodeType]:
        self.codes = {}
        path = self.path()
        try:
            data = marshal.loads(path.read_bytes()) if path else {}
        except (OSError, ValueError, EOFError, TypeError):
            data = {}
        if isinstance(data, dict):
            self.codes = {k: v for k, v in data.items() if isinstance(v, CodeType)}
        return self.codes

    def get(self, source: str, name: str) -> CodeType:
        codes = self.codes if self.codes is not None else self.load()
        self.used.add(source)
        code = codes.get(source)
        if code is None:
            code = codes[source] = compile(source, f"<record {name}>", "exec")
            if not self.dirty:
                self.dirty = True
                atexit.register(self.save)
        return code

    def save(self) -> None:
        path = self.path()
        if path is None or self.codes is None:
            return
        keep = self.codes
        if len(keep) > 4 * len(self.used) + 100:  # stale blocks of older sources: drop them
            keep = {k: v for k, v in keep.items() if k in self.used}
        write_atomically(path, marshal.dumps(keep))


_CODES = _CodeCache()


def _compiled(source: str, name: str) -> CodeType:
    return _CODES.get(source, name)
