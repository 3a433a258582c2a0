r"""The report's blocks as Markdown and HTML, with the names in them (groups, walks, files) made harmless.

A name comes from the user's files (a folder's name is a group, a file's name a walk) and may hold
anything: newlines, backticks, ``|``, ``<img src=x onerror=...>``, terminal escapes. The blocks
mark every name with :func:`name`; then

- in ``report.md`` a name is a code span (its backticks fenced by a longer run, its newlines and
  other control characters shown escaped as ``\n``, ``\x1b``), so a renderer shows it as text,
  never as HTML or Markdown; the prose around it has ``&``, ``<``, ``>`` written as entities and
  its newlines folded, its backticks escaped (no stray code span), and a code block's fence is longer than any run of backticks inside it;
- in ``report.html`` a name is ``<code>`` with its text escaped, as all text is.
"""

from __future__ import annotations

import base64
import html
import re

from pdr.safe_text import printable

__all__ = ["name", "markdown", "html_page"]

_OPEN, _CLOSE = "\x02", "\x03"
_NAMED = re.compile(f"{_OPEN}([^{_OPEN}{_CLOSE}]*){_CLOSE}")


def name(value: object) -> str:
    """``value`` marked as a name for :func:`markdown` / :func:`html_page` (shown as code, escaped)."""
    s = str(value).replace(_OPEN, "\\x02").replace(_CLOSE, "\\x03")
    return f"{_OPEN}{s}{_CLOSE}"


def plain(text: str) -> str:
    """``text`` with the name marks taken out (for a figure's title)."""
    return _NAMED.sub(lambda m: m.group(1), text)


def code_span(text: str) -> str:
    r"""``text`` as one Markdown code span: control characters escaped, a fence longer than any backtick run.

    Examples
    --------
    >>> code_span("a`b")
    '``a`b``'
    >>> code_span("<img src=x>\nnext")
    '`<img src=x>\\nnext`'
    """
    s = printable(text)
    run = max((len(r) for r in re.findall("`+", s)), default=0)
    fence = "`" * (run + 1)
    pad = " " if s.startswith("`") or s.endswith("`") or (s.startswith(" ") and s.endswith(" ") and s.strip()) else ""
    return f"{fence}{pad}{s}{pad}{fence}" if s else "` `"


def _md_prose(text: str) -> str:
    s = " ".join(printable(text, newlines=False).split("\n"))
    s = s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return s.replace("`", "\\`")


def md_text(text: str) -> str:
    """A line of report text as Markdown: each marked name a code span, the prose around it escaped."""
    out, last = [], 0
    for m in _NAMED.finditer(text):
        out.append(_md_prose(text[last:m.start()]))
        out.append(code_span(m.group(1)))
        last = m.end()
    out.append(_md_prose(text[last:]))
    return "".join(out)


def _md_fence(text: str) -> str:
    body = printable(plain(text), newlines=False)
    run = max((len(r) for r in re.findall("`+", body)), default=0)
    fence = "`" * max(3, run + 1)
    return f"{fence}\n{body}\n{fence}"


def markdown(blocks: list[tuple], figs: dict) -> str:
    """``report.md``: the blocks (``h``, ``p``, ``ul``, ``table``, ``fig``, ``code``) as Markdown."""
    out = []
    for bl in blocks:
        if bl[0] == "h":
            out.append("#" * bl[1] + " " + md_text(bl[2]))
        elif bl[0] == "p":
            out.append(md_text(bl[1]))
        elif bl[0] == "ul":
            out += [f"- {md_text(x)}" for x in bl[1]]
        elif bl[0] == "table":
            out.append("| " + " | ".join(md_text(c).replace("|", "\\|") for c in bl[1]) + " |")
            out.append("|" + "---|" * len(bl[1]))
            out += ["| " + " | ".join(md_text(c).replace("|", "\\|") for c in r) + " |" for r in bl[2]]
        elif bl[0] == "fig" and bl[1] in figs:
            out.append(f"![{md_text(bl[2])}]({bl[1]})")
        elif bl[0] == "code":
            out.append(_md_fence(bl[1]))
        out.append("")
    return "\n".join(out)


def html_text(text: str) -> str:
    """A line of report text as HTML: everything escaped, each marked name in ``<code>``."""
    out, last = [], 0
    for m in _NAMED.finditer(text):
        out.append(html.escape(text[last:m.start()]))
        out.append(f"<code>{html.escape(printable(m.group(1)))}</code>")
        last = m.end()
    out.append(html.escape(text[last:]))
    return "".join(out)


_STYLE = ("<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
          "table{border-collapse:collapse;margin:.5em 0;font-size:13px}td,th{border:1px solid #ccc;"
          "padding:2px 6px;text-align:right}td:first-child,th:first-child{text-align:left}"
          "img{max-width:100%}pre{background:#f4f4f4;padding:.5em;overflow-x:auto}</style>")


def html_page(blocks: list[tuple], figs: dict[str, bytes]) -> str:
    """``report.html``: the blocks as one self-contained page (``figs``: each figure's PNG bytes, inlined)."""
    e = html_text
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', "<title>pdr study</title>",
           _STYLE + "</head><body>"]
    for bl in blocks:
        if bl[0] == "h":
            out.append(f"<h{bl[1]}>{e(bl[2])}</h{bl[1]}>")
        elif bl[0] == "p":
            out.append(f"<p>{e(bl[1])}</p>")
        elif bl[0] == "ul":
            out.append("<ul>" + "".join(f"<li>{e(x)}</li>" for x in bl[1]) + "</ul>")
        elif bl[0] == "table":
            out.append("<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in bl[1]) + "</tr>")
            out += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in bl[2]]
            out.append("</table>")
        elif bl[0] == "fig" and bl[1] in figs:
            data = base64.b64encode(figs[bl[1]]).decode("ascii")
            cap = html.escape(plain(bl[2]))
            out.append(f'<figure><img alt="{cap}" src="data:image/png;base64,{data}">'
                       f"<figcaption>{e(bl[2])}</figcaption></figure>")
        elif bl[0] == "code":
            out.append(f"<pre>{html.escape(plain(bl[1]))}</pre>")
    out.append("</body></html>")
    return "\n".join(out)
