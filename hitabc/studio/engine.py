"""The studio's engine: the real Engine, with the trained behavior's transitions going
through the session (the trainer's presses, or the learned transitions and corrections)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from hitabc.runtime.engine import Engine, Stacks
from hitabc.runtime.program import RuntimeProgram

if TYPE_CHECKING:
    from hitabc.studio.session import StudioSession

TRAINING, TESTING, WATCH = "training", "testing", "watch"
AGENT, CONTROLLER = "agent", "controller"


class StudioEngine(Engine):
    """An engine whose trained behavior goes through the session: in training mode its
    states change only when the trainer presses; in testing mode its transitions (learned,
    or the spec's) drive and a press is a correction."""

    def __init__(self, program: RuntimeProgram, scenario: Any, session: StudioSession) -> None:
        self.session = session
        super().__init__(program, scenario)

    def _transit_group(
        self, stacks: Stacks, idx: np.ndarray, level: int, iid: int, s: int, is_agent: bool
    ) -> None:
        inst = self.program.instances[iid]
        session = self.session
        if inst.behavior != session.behavior or session.mode == WATCH:
            super()._transit_group(stacks, idx, level, iid, s, is_agent)
            return
        kind = AGENT if is_agent else CONTROLLER
        pressed = [
            (row, session.pending.pop((kind, int(node))))
            for row, node in enumerate(idx.tolist())
            if (kind, node) in session.pending
        ]
        if session.mode == TRAINING and not pressed:
            return  # the trainer drives: nothing changes without a press
        X = self.features(stacks, inst, level, idx, is_agent)
        if session.mode == TRAINING:
            nxt = np.full(len(idx), s, dtype=np.int64)
        else:
            fn = inst.transitions[s]
            nxt = np.full(len(idx), -1, dtype=np.int64)
            if fn is not None:
                choice = fn.next_states(X)
                mapping = np.asarray(inst.label_index[s] + [-1], dtype=np.int64)
                nxt = mapping[np.where(choice >= 0, choice, -1)]
        names = [st.name for st in inst.states]
        for row, state in pressed:
            t = names.index(state)
            node = int(idx[row])
            before = len(session.store.samples)
            if session.mode == TRAINING:
                if t != s:
                    session.recorder.press(self.tick, node, X[row], inst, s, t)
            else:
                kind_ = "switch" if t != s else "continuation"
                session.recorder.add(self.tick, node, X[row], inst, s, t, kind_, correction=True)
                session.needs_training = True
            session.log_press(before, f"{kind} {node}: {inst.states[s].name} -> {state}")
            nxt[row] = t
        self.apply_next(stacks, idx, level, iid, s, nxt)

    def observe_unpressed(self) -> None:
        """Before a tick runs: every agent or controller running the trained behavior that
        the trainer lets run this tick without a press said "not yet" at the features the
        page shows now; they are kept for the sample of the tick before a switch. (The
        scripted demonstrator keeps the features its rules read inside the tick; they are
        the same but for a flag a sub-behavior raises within that tick, which a person
        cannot see before it happens, and so presses one tick later.)"""
        session = self.session
        for is_agent, stacks in ((True, self.agents), (False, self.ctls)):
            kind = AGENT if is_agent else CONTROLLER
            for inst in self.program.instances:
                if inst.behavior != session.behavior:
                    continue
                for level in range(stacks.levels):
                    running = (stacks.inst[:, level] == inst.id) & (stacks.depth > level)
                    for s in np.unique(stacks.state[running, level]).tolist():
                        idx = np.flatnonzero(running & (stacks.state[:, level] == s))
                        idx = np.asarray(
                            [n for n in idx.tolist() if (kind, n) not in session.pending],
                            dtype=np.int64,
                        )
                        if len(idx):
                            X = self.features(stacks, inst, level, idx, is_agent)
                            session.recorder.observe(self.tick, idx, X, inst, int(s))
