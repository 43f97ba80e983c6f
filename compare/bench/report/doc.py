"""The report's document: blocks written once, rendered as Markdown (README.md) and HTML (index.html)."""
from __future__ import annotations

import html


class Doc:
    """Blocks rendered twice: Markdown (README.md) and HTML (index.html)."""

    def __init__(self):
        self.blocks = []

    def h(self, text, level=2):
        self.blocks.append(("h", level, text))

    def p(self, text):
        self.blocks.append(("p", text))

    def bullets(self, items):
        self.blocks.append(("ul", list(items)))

    def img(self, name, alt):
        self.blocks.append(("img", name, alt))

    def table(self, header, rows):
        self.blocks.append(("table", header, [[cell(c) for c in row] for row in rows]))

    def markdown(self) -> str:
        out = []
        for block in self.blocks:
            if block[0] == "h":
                out.append("#" * block[1] + " " + block[2])
            elif block[0] == "p":
                out.append(block[1])
            elif block[0] == "ul":
                out.extend(f"- {item}" for item in block[1])
            elif block[0] == "img":
                out.append(f"![{block[2]}]({block[1]})")
            else:
                header, rows = block[1], block[2]
                out.append("| " + " | ".join(header) + " |")
                out.append("|" + "---|" * len(header))
                # A cell's own '|' (as in "mean |error|") would split it: Markdown escapes it.
                out.extend("| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows)
            out.append("")
        return "\n".join(out)

    def html(self, title) -> str:
        out = [f"<!doctype html><meta charset='utf-8'><title>{html.escape(title)}</title>",
               "<meta name='viewport' content='width=device-width, initial-scale=1'>",
               "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.45}"
               "table{border-collapse:collapse;font-size:13px;display:block;overflow-x:auto}"
               "td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%;height:auto}"
               "code{background:#f3f3f3;padding:0 3px}</style>"]
        for block in self.blocks:
            if block[0] == "h":
                out.append(f"<h{block[1]} id='{slug(block[2])}'>{html.escape(block[2])}</h{block[1]}>")
            elif block[0] == "p":
                out.append(f"<p>{inline(block[1])}</p>")
            elif block[0] == "ul":
                out.append("<ul>" + "".join(f"<li>{inline(item)}</li>" for item in block[1]) + "</ul>")
            elif block[0] == "img":
                out.append(f"<p><img src='{html.escape(block[1])}' alt='{html.escape(block[2])}'></p>")
            else:
                out.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in block[1]) + "</tr>")
                out.extend("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>" for row in block[2])
                out.append("</table>")
        return "\n".join(out) + "\n"


def slug(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading (and index.html gives its h tag): lower case, spaces to
    hyphens, punctuation dropped."""
    import re

    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def link(text: str, heading: str) -> str:
    """A Markdown link to a heading of the same document."""
    return f"[{text}](#{slug(heading)})"


def inline(text):
    """A Markdown line as HTML: `code`, **bold** and [links](#anchor) (what the report writes)."""
    import re

    escaped = html.escape(text, quote=False)
    parts = escaped.split("`")
    out = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    out = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", out)
    return re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r"<a href='\2'>\1</a>", out)


def cell(value):
    if value is None:
        return "-"
    if isinstance(value, float):
        if value == 0:
            return "0"
        return f"{value:.3g}" if abs(value) < 1e4 else f"{value:,.0f}"
    if isinstance(value, int):
        return f"{value:,}"
    return str(value)




def ms(seconds) -> str:
    """A duration for people: three significant figures, in ms below a second, else in s."""
    return f"{seconds * 1e3:.3g} ms" if seconds < 0.9995 else f"{seconds:.3g} s" if seconds < 1000 else f"{seconds:,.0f} s"


def timing_cell(record, key="total_s") -> str:
    """The typical process's time with its 95% t interval in brackets (the sweep's pooled records); a record
    without one (a single process, or timings of one process) shows its median and "min-max of k" in
    parentheses, never in the interval's brackets."""
    t = record["timing"][key]
    if t.get("ci95") and "center" in t:
        return f"{t['center'] * 1e3:.3g} ms [{t['ci95'][0] * 1e3:.3g}-{t['ci95'][1] * 1e3:.3g}]"
    return f"{t['median'] * 1e3:.3g} ms (min-max {t['min'] * 1e3:.3g}-{t['max'] * 1e3:.3g})"


def spread_cell(record, key="render_s") -> str:
    """The spread between processes and within one, as percentages of the time (log standard deviations)."""
    t = record["timing"][key]
    between, within = t.get("between_cv"), t.get("within_cv")
    if between is None:
        return "-"
    return f"{100 * between:.0f}% / {'-' if within is None else f'{100 * within:.0f}%'}"
