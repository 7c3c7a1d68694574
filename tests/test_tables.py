"""Plain-text tables for a terminal: columns as wide as their widest cell on screen."""

from __future__ import annotations

from bipedctl.outputs.tables import display_width, text_table


def test_text_columns_are_as_wide_as_their_widest_cell_on_screen():
    header = ["law", "θ̇ max [rad/s]", "verdict"]
    rows = [["simple_humanoid_law", "3.5", "walked, 10 steps"], ["pd", "12.25", "fell, 1 step"]]
    lines = text_table(header, rows, right=[1]).splitlines()
    assert display_width("θ̇") == 1  # θ and a combining dot: one column on screen
    assert lines[1] == "-" * 19 + "  " + "-" * 13 + "  " + "-" * 16  # the header is 13 wide
    assert lines[2] == "simple_humanoid_law" + "  " + " " * 10 + "3.5" + "  " + "walked, 10 steps"
    assert lines[3] == "pd" + " " * 17 + "  " + " " * 8 + "12.25" + "  " + "fell, 1 step"
    assert lines[0] == "law" + " " * 16 + "  " + "θ̇ max [rad/s]" + "  " + "verdict"  # no trail
