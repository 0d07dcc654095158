"""Small HTML building blocks shared by the report's sections."""

from __future__ import annotations

import html

__all__ = ["esc", "yes", "table"]


def esc(x) -> str:
    return html.escape(str(x), quote=True)


def yes(v) -> str:
    if v is None:
        return '<span class="na">\u2014</span>'
    return '<span class="yes">\u2713 yes</span>' if v else '<span class="no">\u2717 no</span>'


def table(header, rows, numeric=()) -> str:
    h = "".join(f"<th>{esc(c)}</th>" for c in header)
    body = []
    for r in rows:
        cells = []
        for j, c in enumerate(r):
            cls = ' class="n"' if j in numeric else ""
            cells.append(f"<td{cls}>{c}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{h}</tr></thead><tbody>{''.join(body)}</tbody></table>"
