"""How long the language server takes to check a spec again after an edit.

The spec is the column formation in one file (the robot, the behaviors, the Line controller,
the column and the trainer's rules: about 330 lines, no includes). Two measurements:

* in process: hitabc.model.check on the edited buffer plus the symbol index, as the server does
  on each change;
* end to end: `python -m hitabc lsp` in a child process with no debounce; the time from
  sending textDocument/didChange to receiving its textDocument/publishDiagnostics.

A third measurement opens the trainer's column script, which uses six other files, and edits
it: the server parses the edited file again and reuses the others it parsed before.

Each edit of the first two alternates between a changed threshold (no diagnostics) and a misspelt state (two
errors; three warnings of unused declarations either way), so every check has work to do. Prints medians and the slowest.

    .venv/bin/python benchmarks/lsp_bench.py [--edits 40]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hitabc.editor.client import LspClient  # noqa: E402
from hitabc.editor.index import build_index  # noqa: E402
from hitabc.model.check import check  # noqa: E402

PARTS = ("robot.hitab", "behaviors.hitab", "line.hitab", "column.hitab", "trainer/behaviors.hitab")


def one_file() -> str:
    """The parts without their headers and includes, as one spec."""
    body = ["hitab 1"]
    for part in PARTS:
        text = (ROOT / "specs" / "formations" / part).read_text()
        body += [ln for ln in text.split("\n")[1:] if not ln.startswith("use ")]
    return "\n".join(body)


def edits(text: str, n: int) -> list[str]:
    out = []
    for i in range(n):
        if i % 2:
            out.append(
                text.replace(
                    "states   InitHT(A), AlignTailNeg(H), Done",
                    "states   InitHT(A), AlignTailNge(H), Done",
                )
            )
        else:
            out.append(re.sub(r"DistanceTo\(X\) > 2\.0", f"DistanceTo(X) > 2.{i + 1}", text))
    return out


def server_cpu(client: LspClient) -> float:
    """CPU seconds (user + system) the server process has used so far (Linux: /proc)."""
    try:
        fields = Path(f"/proc/{client.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def ms(xs: list[float]) -> str:
    return f"median {statistics.median(xs) * 1000:.1f} ms, slowest {max(xs) * 1000:.1f} ms"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--edits", type=int, default=40)
    args = ap.parse_args()
    text = one_file()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "column_all.hitab"
        path.write_text(text)
        key = str(path.resolve())
        assert check([str(path)]).ok, "the benchmark spec must have no errors"
        print(
            f"spec: {len(text.splitlines())} lines, {len(text)} characters; load average "
            f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
        )
        inproc, cpu = [], []
        for new in edits(text, args.edits):
            t, c = time.perf_counter(), time.process_time()
            result = check([str(path)], overlay={key: new})
            build_index(result.program)
            inproc.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        print(f"in process (check + index): {ms(inproc)}; CPU time {ms(cpu)}")
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        with LspClient(cwd=tmp, env=env) as client:
            client.initialize(tmp, {"debounce": 0})
            uri = client.open(path)
            client.notification("textDocument/publishDiagnostics", uri=uri, version=1)
            e2e = []
            before = server_cpu(client)
            for version, new in enumerate(edits(text, args.edits), start=2):
                t = time.perf_counter()
                client.change(uri, version, new)
                note = client.notification(
                    "textDocument/publishDiagnostics", uri=uri, version=version
                )
                e2e.append(time.perf_counter() - t)
                errors = [d for d in note["diagnostics"] if d["severity"] == 1]
                assert len(errors) == (2 if version % 2 else 0), note
            per_edit = (server_cpu(client) - before) / args.edits
        print(
            f"end to end (didChange -> publishDiagnostics): {ms(e2e)}; "
            f"server CPU time {per_edit * 1000:.1f} ms per edit (mean)"
        )
        across_files(tmp, env, args.edits)


def across_files(tmp: str, env: dict[str, str], n: int) -> None:
    """The trainer's column script open, which uses six other files: after an edit to it the
    server parses that file again and reuses the others."""
    tree = Path(tmp) / "formations"
    shutil.copytree(ROOT / "specs" / "formations", tree, ignore=shutil.ignore_patterns("*.csv"))
    path = tree / "trainer" / "column.hitab"
    text = path.read_text()
    lines = sum(len(t.splitlines()) for t in check([str(path)]).sources.values())
    with LspClient(cwd=tmp, env=env) as client:
        client.initialize(tmp, {"debounce": 0})
        uri = client.open(path)
        client.notification("textDocument/publishDiagnostics", uri=uri, version=1)
        times = []
        before = server_cpu(client)
        for version in range(2, n + 2):
            new = text.replace("TailProximal(H) < 2.5", f"TailProximal(H) < 2.{version % 10}")
            t = time.perf_counter()
            client.change(uri, version, new)
            client.notification("textDocument/publishDiagnostics", uri=uri, version=version)
            times.append(time.perf_counter() - t)
        per_edit = (server_cpu(client) - before) / n
    print(
        f"across files (trainer/column.hitab and its includes, {lines} lines), end to end: "
        f"{ms(times)}; server CPU time {per_edit * 1000:.1f} ms per edit (mean)"
    )


if __name__ == "__main__":
    main()
