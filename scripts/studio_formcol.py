"""A scripted person trains the column controller (FormCol) from nothing in the studio's
session, as the page drives it: press AlignTailCol at the start, then the next step of the
paper's column each time the page shows the flag its state waits for (Done, HeadDone,
Done). The other behaviors run trained from the shipped demonstrations (FormCol's own are
left out). Writes DIR/demos/FormCol.csv and DIR/lib.json; see docs/studio.md.

    python scripts/studio_formcol.py DIR [EPISODES]
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from hitabc.compiler.pipeline import library_from
from hitabc.studio.session import StudioSession, load_session_demos

ROOT = Path(__file__).resolve().parent.parent
#: state -> (the state pressed next, the flag that says when)
NEXT = {
    "Start": ("AlignTailCol", None),
    "AlignTailCol": ("FaceAway", "Done"),
    "FaceAway": ("FormLine", "HeadDone"),
    "FormLine": ("Done", "Done"),
}


def episode(s: StudioSession, steps: int = 4000) -> int | None:
    for _ in range(steps):
        panel = s.panel()
        assert panel is not None
        if panel["trained_level"] is not None:
            level = panel["levels"][panel["trained_level"]]
            state, flag = NEXT[level["state"]]
            values = {f["name"]: f["value"] for f in level["features"]}
            if flag is None or values[flag] > 0.5:
                s.press(state)
        s.step()
        if s.done():
            return int(s.engine.tick)
    return None


def main() -> None:
    out = Path(sys.argv[1])
    episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    demos = out / "demos"
    demos.mkdir(parents=True, exist_ok=True)
    for f in (ROOT / "specs" / "formations" / "demos").glob("*.csv"):
        if f.name != "FormCol.csv":
            shutil.copy(f, demos / f.name)
    spec = library_from(str(ROOT / "specs" / "formations" / "formations.hitab"))
    s = StudioSession(
        spec,
        "Column",
        {"Mid": 3},
        behavior="FormCol",
        demos=load_session_demos([str(demos)], spec),
        demos_dir=str(demos),
    )
    for ep in range(episodes):
        if ep:
            s.reset()
        print(f"episode {ep}: done at tick {episode(s)}; {len(s.store.samples)} samples")
    s.save_demos()
    s.save_library(str(out / "lib.json"))


if __name__ == "__main__":
    main()
