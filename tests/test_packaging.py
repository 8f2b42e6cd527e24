"""A built wheel works outside the repository: the grammar and the examples ship as package
data (`hitabc examples` copies the examples out), and the runtime is importable as
hitabc.runtime."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_validates_a_shipped_spec_outside_the_repo(tmp_path: Path) -> None:
    wheels = tmp_path / "wheels"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(ROOT),
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(wheels),
        ],
        check=True,
        cwd=tmp_path,
        timeout=300,
    )
    (wheel,) = wheels.glob("hitabc-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "hitabc/grammars/hitab.lark" in names
    assert "hitabc/runtime/engine.py" in names
    assert "hitabc/library/schemas/library.schema.json" in names
    shipped = sorted(
        p.relative_to(ROOT / "specs").as_posix()
        for p in (ROOT / "specs").rglob("*")
        if p.is_file() and p.suffix in (".hitab", ".csv", ".json")
    )
    assert shipped and all(f"hitabc/examples/{rel}" in names for rel in shipped)
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    spec = tmp_path / "column"
    spec.mkdir()
    for f in (ROOT / "specs" / "formations").glob("*.hitab"):
        (spec / f.name).write_text(f.read_text("utf-8"), "utf-8")
    # -I: no user site, no PYTHONPATH from outside, no current directory; the unpacked wheel
    # first, then the venv's site-packages for the dependencies.
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import hitabc, hitabc.cli; "
        "assert hitabc.__file__.startswith(sys.argv[1]), hitabc.__file__; "
        "sys.argv = ['hitabc', 'validate', sys.argv[2]]; hitabc.cli.main()"
    )
    out = subprocess.run(
        [sys.executable, "-I", "-c", code, str(site), str(spec / "column.hitab")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
        env={**os.environ, "PYTHONPATH": ""},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("column.hitab: ok")
    # `hitabc examples` copies the shipped examples out of the installed package.
    code = code.replace("'validate', sys.argv[2]", "'examples', sys.argv[2]")
    copied = tmp_path / "copied"
    out = subprocess.run(
        [sys.executable, "-I", "-c", code, str(site), str(copied)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
        env={**os.environ, "PYTHONPATH": ""},
    )
    assert out.returncode == 0, out.stderr
    assert (
        out.stdout
        == f"{len(shipped)} example files in {copied}/ (start with {copied}/formations/column.hitab)\n"
    )
    assert (
        sorted(p.relative_to(copied).as_posix() for p in copied.rglob("*") if p.is_file())
        == shipped
    )
