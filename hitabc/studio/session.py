"""The studio's training session, with no web code: a world run by the real engine, a
behavior whose transitions the trainer gives by pressing buttons (training mode) or learns
and corrects (testing mode), and the samples so recorded. Samples are recorded by
`PressRecorder`, the very rule `hitabc demonstrate` records with, so the same presses give
the same CSV (docs/studio.md)."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hitabc.core.errors import RunError, UsageError
from hitabc.learning.explain import explain
from hitabc.learning.learners import LearnOptions
from hitabc.learning.presses import PressRecorder, SampleStore
from hitabc.learning.samples import (
    CSV_DIGITS,
    Demonstrations,
    Sample,
    load_demos,
    write_demo_csv,
    write_demo_rows,
)
from hitabc.learning.train import train_from_demos, with_behavior
from hitabc.library.files import save_library
from hitabc.library.model import LibraryData
from hitabc.render.dot import GraphvizError, dot_available, render_behavior, to_image
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.simulate import scenario_of
from hitabc.studio import view
from hitabc.studio.engine import AGENT, CONTROLLER, TESTING, TRAINING, WATCH, StudioEngine
from hitabc.studio.replay import Replay

#: Shortcut keys of the trainer's buttons, in the order of the behavior's states.
KEYS = "123456789abcdefghijklmnopqrstuvwxyz"


@dataclass
class Origin:
    """Where a sample of the session comes from: a file loaded, or this session."""

    file: str = ""

    @property
    def new(self) -> bool:
        return not self.file


@dataclass
class Press:
    """The samples one press recorded (undone together)."""

    samples: list[Sample] = field(default_factory=list)


def scenario_and_entry(
    library: LibraryData, name: str | None, behavior: str | None
) -> tuple[str | None, str]:
    """(the scenario declaration --scenario names, or None; the entry behavior to run): a
    scenario's entry, the entry behavior named, or the behavior trained when it is one."""
    if name is not None and name in library.scenario_table():
        return name, library.scenario_table()[name].entry
    if name is not None:
        return None, name
    if behavior is not None and behavior in library.entries:
        return None, behavior
    raise UsageError(
        "name the entry behavior to run with --scenario NAME; entries "
        "are: " + ", ".join(sorted(library.entries))
    )


class StudioSession:
    """One trainer's session: the library, the world, the behavior trained and its samples.

    `library` is the compiled (untrained) spec, or a trained library to watch; `demos`
    every demonstration loaded (they train the other behaviors, and the trained behavior's
    become the session's first samples); `behavior` the behavior trained (None: watch)."""

    def __init__(
        self,
        library: LibraryData,
        entry: str,
        counts: dict[str, int],
        behavior: str | None = None,
        demos: Demonstrations | None = None,
        demos_dir: str | None = None,
        seed: int = 0,
        before: bool = True,
        learner: str = "tree",
        options: LearnOptions | None = None,
        watch: bool = False,
        scenario: str | None = None,
    ) -> None:
        self.spec = library
        self.entry = entry
        #: the scenario declaration whose world every episode is laid out in (its field,
        #: markers, obstacles and placement, its counts under `counts`); None: the paper's
        #: world for the entry
        self.scenario_name = scenario
        self.scenario = scenario_of(RuntimeProgram(library), scenario)
        self.counts = dict(counts)
        self.learner = learner
        self.options = options or LearnOptions()
        self.before = before
        self.demos = demos or Demonstrations()
        self.demos_dir = demos_dir
        self.messages: list[str] = []
        self.store = SampleStore()
        self.origins: dict[int, Origin] = {}
        self.presses: list[Press] = []
        self.pending: dict[tuple[str, int], str] = {}
        self.selected: tuple[str, int] | None = None
        self.needs_training = False
        self.trained: LibraryData | None = None
        #: the loaded files' contents, by path: a file changed since is kept as a backup
        self._loaded_hash: dict[str, str] = {}
        for f in self.demos.files:
            with contextlib.suppress(OSError):
                self._loaded_hash[str(Path(f).resolve())] = _hash(Path(f).read_bytes())
        self.mode = WATCH if watch else TRAINING
        self.behavior: str | None = None
        self.rules = RuntimeProgram(self.spec)  # the spec's own transitions
        self.rules.entry(entry)
        self.base_library = self._train_others()
        self.library = self.base_library
        self.program = RuntimeProgram(self.library)
        self.episode = 0
        self.seed = seed
        if behavior is not None and not watch:
            self.set_behavior(behavior)
        else:
            self.reset(seed)

    # -- set-up ---------------------------------------------------------------------------
    def _train_others(self) -> LibraryData:
        """The spec trained on every demonstration loaded (the behaviors not trained here
        then run as `hitabc train` would have them)."""
        if not self.demos.samples:
            return self.spec
        return train_from_demos(self.spec, self.demos, self.learner, self.options)

    def behaviors(self) -> list[str]:
        """The behaviors that can be trained: those of the spec that run under the entry."""
        running = {i.behavior for i in self.program.instances if i.behavior}
        return sorted(b for b in self.spec.behaviors if b in running)

    def set_behavior(self, behavior: str) -> None:
        """Train `behavior` from now on: its samples loaded so far become the session's."""
        if behavior not in self.spec.behaviors:
            raise UsageError(
                f"'{behavior}' is not a behavior of the spec; behaviors are: "
                + ", ".join(sorted(self.spec.behaviors))
            )
        if behavior not in self.behaviors():
            raise RunError(
                f"'{behavior}' never runs under '{self.entry}'; choose another "
                "scenario (--scenario) that runs it"
            )
        self.behavior = behavior
        self.store = SampleStore()
        self.origins = {}
        self.presses = []
        episodes = [-1]
        for s in self.demos.samples.get(behavior, []):
            self.store.record(s)
            self.origins[id(s)] = Origin(s.file)
            episodes.append(s.episode)
        self.episode = max(episodes) + 1
        self.mode = TRAINING
        self.trained = None
        self.library = self.base_library
        self.program = RuntimeProgram(self.library)
        if self.store.samples:
            self.train()
        self.reset(self.seed, next_episode=False)

    def reset(self, seed: int | None = None, next_episode: bool = True) -> None:
        """A new episode: the scenario placed anew from `seed` (default: the next seed)."""
        if seed is None:
            seed = self.seed + 1
        if next_episode and hasattr(self, "engine"):
            self.episode += 1
        self.seed = seed
        scenario = build_scenario(
            self.program,
            self.entry,
            self.counts,
            np.random.default_rng(seed),
            scenario=self.scenario,
        )
        self.engine = StudioEngine(self.program, scenario, self)
        self.recorder = PressRecorder(
            self.store,
            self.behavior or "",
            self.episode,
            self.before,
            rules_of=lambda inst: self.rules.instances[inst.id],
        )
        self.pending.clear()
        if self.selected is not None and self.selected[1] >= self._count(self.selected[0]):
            self.selected = None
        if self.selected is None:
            self.selected = self._default_selection()

    def _count(self, kind: str) -> int:
        return self.engine.world.n if kind == AGENT else len(self.engine.ctl_parent)

    def _default_selection(self) -> tuple[str, int] | None:
        """The first agent or controller that runs the trained behavior somewhere."""
        if self.behavior is None:
            return (AGENT, 0) if self.engine.world.n else None
        owners = {i.owner_kind for i in self.program.instances if i.behavior == self.behavior}
        kind = CONTROLLER if owners == {"controller"} else AGENT
        return (kind, 0) if self._count(kind) else None

    # -- running ----------------------------------------------------------------------------
    def step(self, ticks: int = 1) -> None:
        for _ in range(ticks):
            if self.mode == TRAINING and self.recorder.before:
                self.engine.observe_unpressed()
            self.engine.step()
            for (kind, node), state in list(self.pending.items()):
                self.messages.append(
                    f"{kind} {node} does not run {self.behavior} now: the "
                    f"press of {state} is dropped"
                )
            self.pending.clear()
            if self.needs_training:
                self.needs_training = False
                self.train()

    def done(self) -> bool:
        return self.engine.top_done()

    def select(self, kind: str, index: int) -> None:
        if kind not in (AGENT, CONTROLLER) or not 0 <= index < self._count(kind):
            raise UsageError(f"no {kind} {index} in this world")
        self.selected = (kind, index)

    def set_mode(self, mode: str) -> None:
        if mode not in (TRAINING, TESTING) or self.behavior is None:
            raise UsageError(f"mode must be {TRAINING} or {TESTING}, with a behavior trained")
        if mode == TESTING and self.trained is None:
            self.train()
        self.mode = mode

    def states(self) -> list[dict[str, str]]:
        """The trainer's buttons: the trained behavior's states (not Start) and their keys."""
        if self.behavior is None:
            return []
        names = [s for s in self.spec.behaviors[self.behavior].states if s != "Start"]
        return [{"state": s, "key": KEYS[i] if i < len(KEYS) else ""} for i, s in enumerate(names)]

    def press(self, state: str, node: tuple[str, int] | None = None) -> None:
        """The trainer presses `state` for the selected agent or controller (or `node`): it
        takes effect, and records its samples, at the next tick."""
        if self.behavior is None or self.mode == WATCH:
            raise UsageError("nothing is being trained: start the studio with a spec")
        if state not in {s["state"] for s in self.states()}:
            raise UsageError(f"'{state}' is not a state of {self.behavior}")
        node = node or self.selected
        if node is None:
            raise UsageError("select an agent or a controller first")
        self.pending[node] = state

    def log_press(self, before: int, text: str) -> None:
        """Called by the engine after a press: the samples it added form one press."""
        added = [s for s in self.store.samples if id(s) not in self.origins]
        for s in added:
            self.origins[id(s)] = Origin()
        self.presses.append(Press(added))
        self.messages.append(f"{text}: {len(added)} sample(s)")

    # -- samples ----------------------------------------------------------------------------
    def sample_rows(self) -> list[dict[str, Any]]:
        assert self.behavior is not None or not self.store.samples
        return [
            {
                "index": i,
                "episode": s.episode,
                "step": s.step,
                "agent": s.agent,
                "state": s.state,
                "next_state": s.next_state,
                "kind": s.kind,
                "features": [round(v, CSV_DIGITS) for v in s.values],
                "file": self.origins.get(id(s), Origin()).file,
            }
            for i, s in enumerate(self.store.samples)
        ]

    def delete(self, index: int) -> None:
        if not 0 <= index < len(self.store.samples):
            raise UsageError(f"no sample {index}")
        origin = self.origins.get(id(self.store.samples[index]), Origin())
        if not origin.new and Path(origin.file).resolve() != self.demo_path().resolve():
            raise UsageError(f"sample {index} comes from {origin.file}: edit that file")
        self._remove([self.store.samples[index]])

    def undo(self) -> int:
        """Remove the samples of the last press still held; returns how many."""
        while self.presses:
            press = self.presses.pop()
            held = [s for s in press.samples if any(s is x for x in self.store.samples)]
            if held:
                self._remove(held)
                return len(held)
        return 0

    def _remove(self, samples: list[Sample]) -> None:
        ids = {id(s) for s in samples}
        self.store.samples = [s for s in self.store.samples if id(s) not in ids]
        self.store.recorded = {self.store.key(s) for s in self.store.samples}
        self.trained = None if not self.store.samples else self.trained
        if self.mode == TESTING:
            self.train()

    def demonstrations(self, include_session: bool = True) -> Demonstrations:
        """Every sample loaded, the trained behavior's replaced by the session's (rounded
        as the CSV writes them, so training here equals `hitabc train` on the saved file)."""
        out = Demonstrations(
            list(self.demos.files), {b: list(v) for b, v in self.demos.samples.items()}
        )
        if self.behavior is not None:
            out.samples.pop(self.behavior, None)
            if include_session and self.store.samples:
                out.samples[self.behavior] = [self._demo_sample(s) for s in self.store.samples]
        return out

    def _demo_sample(self, s: Sample) -> Sample:
        """A session's sample as `hitabc train` reads it back from the saved CSV."""
        return dataclasses.replace(
            s,
            values=tuple(round(v, CSV_DIGITS) for v in s.values),
            file=self.origins.get(id(s), Origin()).file,
        )

    # -- training ---------------------------------------------------------------------------
    def train(self) -> None:
        """Learn the behavior's transitions from the session's samples, with the learner of
        `hitabc train`, and run them from now on."""
        assert self.behavior is not None
        if not self.store.samples:
            self.trained = None
            self.library = with_behavior(self.base_library, self.spec, self.behavior)
        else:
            only = Demonstrations(
                [], {self.behavior: [self._demo_sample(s) for s in self.store.samples]}
            )
            learned = train_from_demos(self.spec, only, self.learner, self.options)
            self.trained = with_behavior(self.base_library, learned, self.behavior)
            self.library = self.trained
        self.program = RuntimeProgram(self.library)
        if hasattr(self, "engine"):
            self.engine.program = self.program  # the same instances, new transitions

    def explain_text(self) -> str:
        if self.behavior is None:
            return ""
        return explain(self.library, self.behavior)

    def svg(self) -> str:
        """The trained behavior's HFA as SVG: Graphviz when installed, else a ring."""
        if self.behavior is None:
            return ""
        if dot_available():
            try:
                return to_image(render_behavior(self.library, self.behavior), "svg").decode()
            except GraphvizError as e:
                self.messages.append(str(e))
        return view.ring_svg(self.library, self.behavior)

    # -- saving -----------------------------------------------------------------------------
    def demo_path(self, folder: str | None = None) -> Path:
        assert self.behavior is not None
        where = folder or self.demos_dir
        if not where:
            raise UsageError("no demos folder: give one to save into")
        return Path(where) / f"{self.behavior}.csv"

    def save_demos(self, folder: str | None = None) -> str:
        """Write the behavior's samples (loaded from its own file, or new) to
        FOLDER/BEHAVIOR.csv atomically. A file there that is not what was loaded (or last
        saved) is first kept as BEHAVIOR.csv.bak, .bak2 and so on: nothing is lost. Samples
        loaded from other files stay in theirs."""
        if self.behavior is None:
            raise UsageError("nothing is being trained")
        path = self.demo_path(folder)
        path.parent.mkdir(parents=True, exist_ok=True)
        mine = [
            s
            for s in self.store.samples
            if self.origins.get(id(s), Origin()).new
            or Path(self.origins[id(s)].file).resolve() == path.resolve()
        ]
        key = str(path.resolve())
        if path.exists():
            old = path.read_bytes()
            if self._loaded_hash.get(key) != _hash(old):
                backup = _free_backup(path)
                shutil.copyfile(path, backup)
                self.messages.append(f"kept the earlier {path.name} as {backup.name}")
        write_demo_csv(path, self.spec, self.behavior, mine, CSV_DIGITS)
        self._loaded_hash[key] = _hash(path.read_bytes())
        for s in mine:
            self.origins[id(s)] = Origin(str(path))
        self.messages.append(f"{len(mine)} samples -> {path}")
        return str(path)

    def csv_text(self) -> str:
        """The behavior's session samples as the CSV that save_demos writes."""
        assert self.behavior is not None
        buf = io.StringIO()
        write_demo_rows(buf, self.spec, self.behavior, self.store.samples, CSV_DIGITS)
        return buf.getvalue()

    def save_library(self, path: str) -> str:
        """The spec trained on every demonstration, the session's included, as `hitabc
        train` would write it from the saved CSVs."""
        demos = self.demonstrations()
        if not demos.samples:
            raise UsageError("no samples to train from")
        library = train_from_demos(self.spec, demos, self.learner, self.options)
        save_library(library, path)
        self.messages.append(f"trained library -> {path}")
        return path

    # -- what the page shows ----------------------------------------------------------------
    def scene(self) -> dict[str, Any]:
        """What does not change during an episode (view.scene)."""
        return view.scene(self)

    def frame(self) -> dict[str, Any]:
        """The world now (view.frame)."""
        return view.frame(self)

    def panel(self) -> dict[str, Any] | None:
        """The selected agent's or controller's stack (view.panel)."""
        return view.panel(self)

    def status(self) -> dict[str, Any]:
        return {
            "scene": self.scene(),
            "frame": self.frame(),
            "samples": self.sample_rows(),
            "explain": self.explain_text(),
        }


def _hash(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _free_backup(path: Path) -> Path:
    n = 1
    while True:
        candidate = path.with_name(path.name + (".bak" if n == 1 else f".bak{n}"))
        if not candidate.exists():
            return candidate
        n += 1


def load_session_demos(paths: list[str], library: LibraryData) -> Demonstrations:
    """Every demonstration of the folders and files given, checked against the library
    (a bad file is an error here, as in `hitabc train`)."""
    existing = [
        p for p in paths if Path(p).is_file() or (Path(p).is_dir() and any(Path(p).glob("*.csv")))
    ]
    if not existing:
        return Demonstrations()
    return load_demos(existing, library)


__all__ = ["AGENT", "CONTROLLER", "TESTING", "TRAINING", "WATCH", "Replay", "StudioSession"]
