"""The registry of vectorised primitives: every feature and atomic behavior of the primitive
catalogue (runtime/features.py, runtime/actions.py) and those a user module adds."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Sequence

from hitabc.core.catalog import BUILTIN_PRIMITIVES, Catalog, PrimitiveKind, PrimitiveSpec
from hitabc.core.errors import HitabError, RunError
from hitabc.runtime.actions import BUILTIN_ACTIONS, Action
from hitabc.runtime.features import BUILTIN_FEATURES, Feature
from hitabc.runtime.geometry import sense_ahead

__all__ = [
    "ACTIONS",
    "BUILTIN_NAMES",
    "FEATURES",
    "USER_SPECS",
    "Action",
    "Feature",
    "catalog_with_user_primitives",
    "load_user_module",
    "register_action",
    "register_feature",
    "sense_ahead",
    "unimplemented",
    "unregister",
]

FEATURES: dict[str, Feature] = dict(BUILTIN_FEATURES)
ACTIONS: dict[str, Action] = dict(BUILTIN_ACTIONS)

#: Specs of primitives registered at run time, by name, in registration order.
USER_SPECS: dict[str, PrimitiveSpec] = {}
_SPECS_BY_MODULE: dict[str, list[PrimitiveSpec]] = {}

#: The built-in primitives (a user module cannot replace them): their features only read
#: their targets, so the engine may hand the same resolved target to several of them.
BUILTIN_NAMES = frozenset(p.name for p in BUILTIN_PRIMITIVES)


def _register(spec: PrimitiveSpec, fn: Callable[..., object]) -> PrimitiveSpec:
    if not spec.name.isidentifier():
        raise RunError(f"primitive name {spec.name!r} is not an identifier")
    if spec.name in BUILTIN_NAMES or spec.name in USER_SPECS:
        raise RunError(f"primitive {spec.name!r} is already defined")
    if not callable(fn):
        raise RunError(f"primitive {spec.name!r}: implementation is not callable")
    USER_SPECS[spec.name] = spec
    _SPECS_BY_MODULE.setdefault(getattr(fn, "__module__", None) or "", []).append(spec)
    return spec


def register_feature(
    name: str, params: Sequence[str], fn: Feature, doc: str = "", units: str = ""
) -> PrimitiveSpec:
    """Add a feature `fn(world, idx, *targets) -> (k,) float64`; returns its spec."""
    spec = _register(PrimitiveSpec(name, PrimitiveKind.FEATURE, tuple(params), doc, units), fn)
    FEATURES[name] = fn
    return spec


def register_action(name: str, params: Sequence[str], fn: Action, doc: str = "") -> PrimitiveSpec:
    """Add an atomic behavior `fn(world, idx, entered, *targets) -> (speed, turn)`."""
    spec = _register(PrimitiveSpec(name, PrimitiveKind.ATOMIC, tuple(params), doc), fn)
    ACTIONS[name] = fn
    return spec


def unregister(name: str) -> None:
    """Remove a user primitive (tests, interactive sessions); built-ins cannot be removed."""
    if name not in USER_SPECS:
        raise RunError(f"{name!r} is not a user primitive")
    del USER_SPECS[name]
    FEATURES.pop(name, None)
    ACTIONS.pop(name, None)
    for specs in _SPECS_BY_MODULE.values():
        specs[:] = [s for s in specs if s.name != name]


def load_user_module(module_name: str) -> list[PrimitiveSpec]:
    """Import the module the user named (the only dynamic import in hitabc) and return the
    specs it registers, to extend a validator Catalog with `Catalog.add`."""
    before = set(USER_SPECS)
    # A path to a .py file is loaded as the module hitabc_primitives_<its stem>.
    is_file = module_name.endswith(".py")
    name = "hitabc_primitives_" + module_name.replace("\\", "/").rsplit("/", 1)[-1][:-3]
    name = name if is_file else module_name
    try:
        if is_file:
            spec = importlib.util.spec_from_file_location(name, module_name)
            if spec is None or spec.loader is None:
                raise OSError("not a Python file")
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
        else:
            importlib.import_module(module_name)
    except HitabError:
        raise
    except Exception as e:
        raise RunError(f"cannot load primitives module {module_name!r}: {e}") from e
    mine = {s.name for s in _SPECS_BY_MODULE.get(name, [])}
    return [s for n, s in USER_SPECS.items() if n not in before or n in mine]


def catalog_with_user_primitives() -> Catalog:
    """The built-in catalogue plus every primitive registered so far."""
    catalog = Catalog.builtin()
    for spec in USER_SPECS.values():
        catalog.add(spec)
    return catalog


def unimplemented() -> tuple[list[str], list[str]]:
    """(catalogue entries without an implementation, implementations without an entry)."""
    specs = {p.name: p.kind for p in BUILTIN_PRIMITIVES} | {
        n: s.kind for n, s in USER_SPECS.items()
    }
    impls = {n: PrimitiveKind.FEATURE for n in FEATURES} | {
        n: PrimitiveKind.ATOMIC for n in ACTIONS
    }
    missing = sorted(n for n, k in specs.items() if impls.get(n) is not k)
    extra = sorted(n for n, k in impls.items() if specs.get(n) is not k)
    return missing, extra
