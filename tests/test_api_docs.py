"""docs/api.md is run as it is: every Python code block, in order, in one namespace, from a
scratch folder that sees the checkout's specs and docs examples."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
API_DOC = ROOT / "docs" / "api.md"


def code_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), re.S)


def test_the_api_page_runs_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "specs").symlink_to(ROOT / "specs")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "examples").symlink_to(ROOT / "docs" / "examples")
    monkeypatch.chdir(tmp_path)
    blocks = code_blocks(API_DOC)
    assert len(blocks) >= 8
    namespace: dict[str, object] = {}
    for i, block in enumerate(blocks):
        exec(compile(block, f"{API_DOC.name} block {i + 1}", "exec"), namespace)  # noqa: S102
    assert (tmp_path / "lib.json").is_file()


def test_every_public_name_is_documented() -> None:
    import hitabc

    text = API_DOC.read_text(encoding="utf-8")
    missing = [n for n in hitabc.__all__ if n != "__version__" and f"hitabc.{n}" not in text]
    assert missing == []


def test_the_root_names_resolve_and_are_cheap_to_import() -> None:
    import subprocess
    import sys

    code = (
        "import sys, hitabc; heavy = [m for m in ('numpy', 'sklearn', 'networkx', 'lark') "
        "if m in sys.modules]; print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    import hitabc

    for name in hitabc.__all__:
        assert getattr(hitabc, name) is not None
