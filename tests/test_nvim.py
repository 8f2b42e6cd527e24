"""A real editor against the server: headless Neovim (Debian's `neovim` package) opens a copy
of a shipped spec with a misspelt name, starts `hitabc lsp` as docs/editors.md sets it up,
and reports the diagnostics and a hover it received (scripts/nvim_lsp_check.lua). Skipped
when nvim is not installed."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "nvim_lsp_check.lua"
NVIM = shutil.which("nvim")

pytestmark = pytest.mark.skipif(NVIM is None, reason="needs Neovim (apt-get install neovim)")


def _documented_init(tmp_path: Path) -> Path:
    """The Neovim 0.7 set-up of docs/editors.md, as an init.lua."""
    doc = (ROOT / "docs" / "editors.md").read_text()
    after = doc[doc.index("Neovim 0.7 has neither") :]
    start = after.index("```lua\n") + len("```lua\n")
    block = after[start : after.index("\n```", start)]
    assert "vim.lsp.start_client" in block and "buf_attach_client" in block
    init = tmp_path / "init.lua"
    init.write_text(block + "\n")
    return init


def test_neovim_shows_the_diagnostic_and_the_hover(tmp_path: Path) -> None:
    specs = tmp_path / "formations"
    shutil.copytree(ROOT / "specs" / "formations", specs, ignore=shutil.ignore_patterns("*.csv"))
    column = specs / "column.hitab"
    text = column.read_text().replace("AlignTailNeg(H), Done", "AlignTailNge(H), Done")
    column.write_text(text)
    lines = text.split("\n")
    typo_line = next(i for i, t in enumerate(lines) if "AlignTailNge" in t)
    hover_line = next(i for i, t in enumerate(lines) if t.startswith("behavior FormCol(A)"))
    out = tmp_path / "nvim.json"
    env = dict(
        os.environ,
        HITAB_FILE=str(column),
        HITAB_OUT=str(out),
        HITAB_HOVER=f"{hover_line},12",
        # `hitabc` on PATH, as the set-up expects: the one of the environment under test
        PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
    )
    assert NVIM is not None
    init = _documented_init(tmp_path)
    run = subprocess.run(
        [NVIM, "--headless", "-u", str(init), "-i", "NONE", "-c", f"luafile {SCRIPT}"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert out.exists(), run.stderr + run.stdout
    report = json.loads(out.read_text())
    assert report["filetype"] == "hitab" and report["from_config"], report
    assert report["waited"]
    first = min(report["diagnostics"], key=lambda d: (d["line"], d["col"]))
    assert (first["line"], first["col"], first["code"], first["source"]) == (
        typo_line,
        lines[typo_line].index("AlignTailNge"),
        "E012",
        "hitabc",
    )
    assert first["message"].startswith(
        "unknown behavior 'AlignTailNge' (did you mean 'AlignTailNeg'?)"
    )
    assert first["severity"] == 1  # vim.diagnostic.severity.ERROR
    assert "behavior FormCol(A) for Line" in report["hover"]
    assert "states   AlignTailCol(A), FaceAway(T), FormLine(A), Done" in report["hover"]
