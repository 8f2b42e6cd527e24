"""What every typed library object shares: JSON frozen into read-only values and back, and
the `to_json` of a dataclass (its fields, under their JSON keys, None ones left out when
marked OPTIONAL)."""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, TypeVar

#: JSON as read-only values: tuples for arrays, read-only mappings for objects.
Frozen = Any

T = TypeVar("T")

#: A field left out of the JSON when it holds None (a key some objects have and others not).
OPTIONAL: Mapping[str, Any] = MappingProxyType({"omit_none": True})


def freeze(value: Any) -> Frozen:
    """JSON (dicts, lists, scalars) as read-only values."""
    if isinstance(value, dict):
        return MappingProxyType({k: freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(freeze(v) for v in value)
    return value


def thaw(value: Any) -> Any:
    """The JSON of a value: dataclasses, tuples and read-only mappings back to plain data."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return value.to_json()  # type: ignore[attr-defined]  # every library class has one
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Mapping):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [thaw(v) for v in value]
    return value


def _dataclass_json(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None and f.metadata.get("omit_none"):
            continue
        out[f.metadata.get("key", f.name)] = thaw(value)
    return out


def _map(doc: Mapping[str, Any], build: Callable[[Any], T]) -> Mapping[str, T]:
    return MappingProxyType({k: build(v) for k, v in doc.items()})


def _names(values: Any) -> tuple[str, ...]:
    return tuple(str(v) for v in values)


class _Json:
    """What every library object shares: its JSON form."""

    __slots__ = ()

    def to_json(self) -> dict[str, Any]:
        return _dataclass_json(self)
