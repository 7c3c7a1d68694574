"""Tables in two renderings: aligned plain text for a terminal, Markdown for a file.

One table (a header and rows of cells, all text), two readers: a terminal shows
:func:`text_table`, each column padded to its widest cell; a Markdown viewer
renders :func:`markdown_table`, whose cells have their pipes escaped (``|x|`` would
end the cell). Neither carries the other's markup.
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


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """``rows`` under ``header`` as a Markdown table, pipes in cells escaped."""

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(markdown_cell(cell) for cell in cells) + " |"

    return "\n".join([line(header), "|" + "---|" * len(header), *(line(row) for row in rows)])


def markdown_cell(text: str) -> str:
    """Text safe inside a Markdown table cell (|x| would end the cell)."""
    return text.replace("|", "\\|")
