"""``report.html``: the report as one self-contained file (images inlined), to mail or attach.

It renders the subset of Markdown that ``studies.report`` writes: headings, paragraphs,
pipe tables, images, bullet lists, ``**bold**`` and ``code``.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from groundwork.files import write_text

STYLE = (
    "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
    "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;font-size:90%}"
    "th{background:#f3f3f3}td.n{text-align:right}img{max-width:100%;margin:4px}code{background:#f3f3f3}"
)
IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)]+)\)")


def inline(text: str, base: Path) -> str:
    """Escape one line of text and render its images, bold and code spans."""
    parts, last = [], 0
    for match in IMAGE.finditer(text):
        parts.append(spans(text[last : match.start()]))
        path = base / match.group(2)
        if path.is_file():
            data = base64.b64encode(path.read_bytes()).decode()
            parts.append(f'<img alt="{html.escape(match.group(1))}" src="data:image/png;base64,{data}">')
        last = match.end()
    parts.append(spans(text[last:]))
    return "".join(parts)


def spans(text: str) -> str:
    text = html.escape(text)
    text = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", text)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", text)


def table(rows: list[str], base: Path) -> str:
    cells = [[c.strip() for c in row.strip().strip("|").split("|")] for row in rows]
    align = ["n" if c.endswith(":") else "" for c in cells[1]] if len(cells) > 1 else []
    head = "".join(f"<th>{inline(c, base)}</th>" for c in cells[0])
    body = "".join(
        "<tr>"
        + "".join(
            f'<td class="{align[k] if k < len(align) else ""}">{inline(c, base)}</td>'
            for k, c in enumerate(row)
        )
        + "</tr>"
        for row in cells[2:]
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def markdown_to_html(markdown: str, base: Path) -> str:
    out, block = [], []
    lines = markdown.splitlines() + [""]
    for line in lines:
        if line.startswith("|"):
            block.append(line)
            continue
        if block:
            out.append(table(block, base))
            block = []
        heading = re.match(r"(#+) (.*)", line)
        if heading:
            level = len(heading.group(1))
            out.append(f"<h{level}>{spans(heading.group(2))}</h{level}>")
        elif line.startswith("- "):
            out.append(f"<ul><li>{inline(line[2:], base)}</li></ul>")
        elif line.strip():
            out.append(f"<p>{inline(line, base)}</p>")
    return "\n".join(out)


def write_html(report: Path) -> Path:
    """``report.html`` beside ``report.md``."""
    body = markdown_to_html(report.read_text(), report.parent)
    title = html.escape(report.read_text().splitlines()[0].lstrip("# "))
    page = f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title><style>{STYLE}</style></head><body>{body}</body></html>"
    return write_text(report.with_suffix(".html"), page)
