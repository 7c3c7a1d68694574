"""Tables: aligned plain text for a terminal, Markdown for a file, from the same cells."""

from __future__ import annotations

from bipedctl.outputs.tables import display_width, markdown_table, text_table


def test_text_columns_are_as_wide_as_their_widest_cell_on_screen():
    header = ["law", "θ̇ max [rad/s]", "verdict"]
    rows = [["simple_humanoid_law", "3.5", "walked, 10 steps"], ["pd", "12.25", "fell, 1 step"]]
    lines = text_table(header, rows, right=[1]).splitlines()
    assert display_width("θ̇") == 1  # θ and a combining dot: one column on screen
    assert lines[1] == "-" * 19 + "  " + "-" * 13 + "  " + "-" * 16  # the header is 13 wide
    assert lines[2] == "simple_humanoid_law" + "  " + " " * 10 + "3.5" + "  " + "walked, 10 steps"
    assert lines[3] == "pd" + " " * 17 + "  " + " " * 8 + "12.25" + "  " + "fell, 1 step"
    assert lines[0] == "law" + " " * 16 + "  " + "θ̇ max [rad/s]" + "  " + "verdict"  # no trail


def test_markdown_escapes_the_pipes_a_cell_holds_and_text_does_not():
    rows = [["ctc", "max |F_x|/(μ F_z) = 2.17"]]
    assert markdown_table(["law", "why"], rows).splitlines() == [
        "| law | why |",
        "|---|---|",
        "| ctc | max \\|F_x\\|/(μ F_z) = 2.17 |",
    ]
    assert "\\" not in text_table(["law", "why"], rows)
