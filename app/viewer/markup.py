"""User text inside the viewer's markdown: shown as typed, never as markup.

Viser renders a markdown element's content as markdown with raw HTML allowed, so a name
such as ``<iframe srcdoc=...>`` or ``![](http://beacon)`` would become live markup. Every
name, message or other text that did not come from this code passes :func:`text` first.
"""

from __future__ import annotations

__all__ = ["text"]

_HTML = {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}
_MARKDOWN = frozenset("\\`*_{}[]()#+-.!|~:=^$")


def text(value: object) -> str:
    """``value`` as literal text in markdown: HTML characters as entities, markdown
    punctuation backslash-escaped, line breaks as spaces (a name is one line)."""
    s = " ".join(str(value).split())
    return "".join(_HTML[c] if c in _HTML else "\\" + c if c in _MARKDOWN else c for c in s)
