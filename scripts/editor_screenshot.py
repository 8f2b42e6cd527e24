"""Make docs/editors-diagnostics.png: a .hitab file as an editor shows it with `hitabc lsp`.

The diagnostics and the hover text are the language server's own answers, asked through the
protocol (hitabc.editor.client, as an editor asks); the code is coloured by the Pygments
lexer `hitab`. The page is drawn by headless Chromium.

    .venv/bin/python scripts/editor_screenshot.py [--out docs/editors-diagnostics.png]
"""

from __future__ import annotations

import argparse
import html
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from pygments.lexers import get_lexer_by_name
from pygments.token import Comment, Keyword, Name, Number, Operator, String, _TokenType

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hitabc.editor.client import LspClient  # noqa: E402

SPEC = ROOT / "docs" / "examples" / "column-typo.hitab"
HOVER_AT = ("FinishLine", 12)  # hover on this name, on this 1-based line

COLOURS = [
    (Comment, "#6a9955"),
    (String, "#ce9178"),
    (Number, "#b5cea8"),
    (Keyword.Declaration, "#569cd6"),
    (Keyword.Namespace, "#c586c0"),
    (Keyword, "#c586c0"),
    (Operator.Word, "#c586c0"),
    (Name.Function, "#dcdcaa"),
    (Name.Class, "#4ec9b0"),
    (Name.Constant, "#4fc1ff"),
    (Name.Builtin, "#4ec9b0"),
    (Operator, "#d4d4d4"),
    (Name, "#9cdcfe"),
]


def colour(tok: _TokenType) -> str:
    for kind, c in COLOURS:
        if tok in kind:
            return c
    return "#d4d4d4"


def code_html(text: str, underline: set[tuple[int, int]]) -> list[str]:
    """One HTML line per source line; (line, col) pairs in `underline` (0-based) get a red
    wavy underline."""
    lines: list[list[tuple[str, str]]] = [[]]
    for tok, value in get_lexer_by_name("hitab").get_tokens(text):
        for i, part in enumerate(value.split("\n")):
            if i:
                lines.append([])
            if part:
                lines[-1].append((colour(tok), part))
    out = []
    for n, parts in enumerate(lines):
        cells = []
        col = 0
        for c, part in parts:
            for ch in part:
                style = f"color:{c}"
                klass = ' class="err"' if (n, col) in underline else ""
                cells.append(f'<span style="{style}"{klass}>{html.escape(ch)}</span>')
                col += 1
        out.append("".join(cells))
    return out


def markdown(md: str) -> str:
    """The little Markdown a hover holds: a fenced hitab block and paragraphs."""
    out = []
    for block in re.split(r"\n\n(?=[^`])", md):
        m = re.match(r"```hitab\n(.*?)\n```", block, re.S)
        if m:
            out.append(
                '<pre class="hover-code">' + "<br>".join(code_html(m.group(1), set())) + "</pre>"
            )
        else:
            text = html.escape(block)
            text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
            out.append(f"<p>{text}</p>")
    return "".join(out)


def ask_server() -> tuple[list[dict], str, tuple[int, int]]:
    with LspClient(cwd=str(ROOT)) as client:
        client.initialize(str(ROOT), {"debounce": 0})
        uri = client.open(SPEC)
        diags = client.notification("textDocument/publishDiagnostics", uri=uri)["diagnostics"]
        word, line = HOVER_AT
        col = SPEC.read_text().split("\n")[line - 1].index(word) + 2
        hover = client.at("textDocument/hover", uri, line - 1, col)
    return diags, hover["contents"]["value"], (line - 1, col - 2)


def page(diags: list[dict], hover: str, at: tuple[int, int]) -> str:
    text = SPEC.read_text().rstrip("\n")
    under = set()
    for d in diags:
        s, e = d["range"]["start"], d["range"]["end"]
        for c in range(s["character"], e["character"]):
            under.add((s["line"], c))
    lines = code_html(text, under)
    marks = {d["range"]["start"]["line"] for d in diags}
    rows = []
    for n, line in enumerate(lines):
        gutter = '<span class="dot">●</span>' if n in marks else ""
        rows.append(
            f'<div class="row"><span class="ln">{gutter}{n + 1}</span>'
            f'<span class="src">{line or "&nbsp;"}</span></div>'
        )
    problems = "".join(
        f'<div class="problem"><span class="icon">●</span> {html.escape(d["message"])} '
        f'<span class="where">hitabc({d["code"]}) [Ln {d["range"]["start"]["line"] + 1}, '
        f"Col {d['range']['start']['character'] + 1}]</span></div>"
        for d in diags
    )
    top = 8 + 21 * (at[0] + 1) + 2
    left = min(70 + 8.4 * at[1], 1100 - 660)  # kept inside the window, as editors do
    return f"""<!doctype html><html><head><meta charset="utf-8"><style>
body {{ margin:0; background:#1e1e1e; font-family: 'DejaVu Sans Mono', monospace;
       font-size:14px; color:#d4d4d4; }}
.tab {{ background:#2d2d2d; color:#fff; padding:8px 16px; font-family:'DejaVu Sans',sans-serif;
        font-size:13px; border-bottom:1px solid #252526; height:20px; }}
.tab b {{ color:#e2c08d; }}
.editor {{ padding-top:8px; position:relative; }}
.row {{ height:21px; line-height:21px; white-space:pre; }}
.ln {{ display:inline-block; width:50px; text-align:right; color:#858585; padding-right:20px; }}
.dot {{ color:#f14c4c; font-size:10px; padding-right:6px; }}
.err {{ text-decoration: underline wavy #f14c4c; text-underline-offset:3px; }}
.hover {{ position:absolute; top:{top}px; left:{left}px; width:620px; background:#252526;
          border:1px solid #454545; padding:4px 10px; font-family:'DejaVu Sans',sans-serif;
          font-size:13px; box-shadow:0 2px 8px #000; }}
.hover p {{ margin:6px 0; line-height:1.4; }}
.hover code {{ font-family:'DejaVu Sans Mono',monospace; color:#d7ba7d; }}
.hover-code {{ font-family:'DejaVu Sans Mono',monospace; font-size:13px; margin:6px 0;
               border-bottom:1px solid #454545; padding-bottom:6px; white-space:pre; }}
.panel {{ position:absolute; bottom:0; left:0; right:0; background:#1e1e1e;
          border-top:1px solid #414141; font-family:'DejaVu Sans',sans-serif; font-size:13px; }}
.panel .title {{ padding:6px 16px; color:#e7e7e7; text-transform:uppercase; font-size:11px;
                 border-bottom:1px solid #2b2b2b; }}
.problem {{ padding:4px 24px; }}
.icon {{ color:#f14c4c; }}
.where {{ color:#8c8c8c; padding-left:8px; }}
</style></head><body>
<div class="tab"><b>column-typo.hitab</b> &nbsp;&nbsp; docs/examples</div>
<div class="editor">{"".join(rows)}
<div class="hover">{markdown(hover)}</div></div>
<div class="panel"><div class="title">Problems ({len(diags)})</div>{problems}</div>
</body></html>"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "editors-diagnostics.png"))
    args = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        sys.exit("chromium is needed (apt-get install chromium)")
    diags, hover, at = ask_server()
    with tempfile.TemporaryDirectory() as tmp:
        page_file = Path(tmp) / "editor.html"
        page_file.write_text(page(diags, hover, at), "utf-8")
        subprocess.run(
            [
                chromium,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--hide-scrollbars",
                f"--screenshot={Path(args.out).resolve()}",
                "--window-size=1100,640",
                page_file.as_uri(),
            ],
            check=True,
            capture_output=True,
            cwd=tmp,
        )
    print(f"{args.out}: {len(diags)} diagnostic(s), hover on {HOVER_AT[0]}")


if __name__ == "__main__":
    main()
