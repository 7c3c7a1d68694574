"""Tables as aligned plain text, for a terminal.

A terminal shows :func:`text_table`: each column padded to its widest cell as
displayed, no markup. The same cells go into files as Markdown
(:func:`bipedctl.outputs.report.text.table`, pipes escaped).
"""

from __future__ import annotations

import unicodedata
from collections.abc import Collection, Sequence

#: Spaces between two columns of a text table.
COLUMN_GAP = 2


def display_width(text: str) -> int:
    """Columns ``text`` takes on a terminal: its characters, combining marks (θ̇'s dot) excepted."""
    return sum(not unicodedata.combining(character) for character in text)


def text_table(
    header: Sequence[str], rows: Sequence[Sequence[str]], right: Collection[int] = ()
) -> str:
    """``rows`` under ``header`` as aligned plain text, a rule of dashes under the header.

    Each column is as wide as its widest cell (:func:`display_width`), columns
    :data:`COLUMN_GAP` spaces apart; the columns numbered in ``right`` (numbers) are
    right-aligned, the others left-aligned; lines carry no trailing spaces.
    """
    widths = [max(display_width(cell) for cell in column)
              for column in zip(header, *rows, strict=True)]  # fmt: skip

    def line(cells: Sequence[str]) -> str:
        padded = []
        for k, (cell, width) in enumerate(zip(cells, widths, strict=True)):
            fill = " " * (width - display_width(cell))
            padded.append(fill + cell if k in right else cell + fill)
        return (" " * COLUMN_GAP).join(padded).rstrip()

    rule = (" " * COLUMN_GAP).join("-" * width for width in widths)
    return "\n".join([line(header), rule, *(line(row) for row in rows)])
