"""A scenario of a library's `scenarios` section (docs/library-format.md) as a typed,
read-only object of the library (hitabc.library.model.LibraryData.scenarios)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hitabc.library.model import OPTIONAL, Frozen, _Json, freeze


@dataclass(frozen=True, slots=True)
class Scenario(_Json):
    """A scenario of the spec (docs/language.md, Scenarios): the entry it runs, the world it
    lays out and the tests that judge a run. The entry and the limits are typed; the field,
    markers, obstacles, placements and test trees are kept as written (read-only), for the
    world builder and the judge (hitabc.runtime.layout, hitabc.runtime.success), which read
    them as JSON (`to_json`)."""

    entry: str
    field: Mapping[str, Frozen] | None
    markers: Mapping[str, Frozen]
    obstacles: tuple[Frozen, ...]
    place: Mapping[str, Frozen]
    success: Mapping[str, Frozen] | None
    failure: Mapping[str, Frozen] | None
    steps: int | None
    source: str | None = dataclasses.field(default=None, metadata=OPTIONAL)

    @property
    def hold(self) -> int | None:
        """The ticks the success test must hold (None: the default)."""
        return None if self.success is None else self.success.get("hold")

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Scenario:
        return cls(
            entry=doc["entry"],
            field=freeze(doc["field"]),
            markers=freeze(dict(doc["markers"])),
            obstacles=freeze(list(doc["obstacles"])),
            place=freeze(dict(doc["place"])),
            success=freeze(doc["success"]),
            failure=freeze(doc["failure"]),
            steps=doc["steps"],
            source=doc.get("source"),
        )
