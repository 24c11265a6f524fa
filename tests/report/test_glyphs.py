"""Unicode weld ids in plots: no matplotlib glyph warnings (they would land on stderr)."""

from __future__ import annotations

import warnings

from lfwbatch.report.figures import embed, mpl_text, new_figure

WELD_ID = "LF60-焊接-1-é"


def _draw(title: str) -> list[str]:
    fig, axes = new_figure(4.0, 2.0)
    axes.flat[0].set_title(title)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        embed(fig, "a weld")
    return [str(w.message) for w in caught if "missing from" in str(w.message)]


def test_characters_the_font_lacks_are_drawn_as_code_points():
    assert mpl_text(WELD_ID) == "LF60-U+710AU+63A5-1-é"  # é is in the font, kept
    assert _draw(WELD_ID)  # drawn raw, matplotlib warns about the missing glyphs
    assert _draw(mpl_text(WELD_ID)) == []
