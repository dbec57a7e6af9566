"""Names in the viewer's markdown stay text: rendered, they give back exactly what was typed."""

import html

from hypothesis import given
from hypothesis import strategies as st
from markdown_it import MarkdownIt

from app.viewer.markup import text

# CommonMark with raw HTML on, as viser's client renders markdown (react-markdown + raw DOM).
MD = MarkdownIt("commonmark", {"html": True, "linkify": False}).enable(["table",
                                                                       "strikethrough"])
PAYLOADS = [
    "<iframe srcdoc=\"<script>parent.document.title='pwned'</script>\"></iframe>",
    "<object data=\"data:text/html,<script>alert(1)</script>\"></object>",
    "<style>body{display:none}</style>", "![x](http://beacon.invalid/a.png)",
    "<img src=x onerror=alert(1)>", "**bold** _it_ `code` [l](javascript:alert(1))",
    "# heading", "> quote", "1. list", "- item", "| a | b |", "&lt;iframe&gt;", "a\\*b",
]


def shown(s: str) -> str:
    """The text a browser shows for ``text(s)``, which must be a single paragraph."""
    out = MD.render(text(s))
    assert out.startswith("<p>") and out.endswith("</p>\n"), out
    inner = out[3:-5]
    assert "<" not in inner and ">" not in inner, out  # no element of any kind
    return html.unescape(inner)


def test_the_payloads_render_as_their_own_text():
    for p in PAYLOADS:
        assert shown(p) == p


@given(st.text(st.characters(blacklist_categories=("Cs", "Cc", "Zl", "Zp", "Zs")),
               min_size=1, max_size=40))
def test_any_name_renders_as_one_paragraph_of_itself(name):
    assert shown(name) == name
