"""The command line: return codes, listings, and the README's commands as a new user runs them."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import pytest

import bipedctl as bc
from bipedctl.cli.main import main

README = Path(__file__).resolve().parents[1] / "README.md"


def _quick_start_commands() -> list[str]:
    text = README.read_text()
    block = text.split("## Quick start", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    return [line.split("#", 1)[0].strip() for line in block.strip().splitlines()]


def test_readme_quick_start_is_exactly_two_commands_with_their_installs():
    commands = _quick_start_commands()
    assert len(commands) == 2
    assert commands[0].startswith("pip install . && bipedctl run")
    assert commands[1] == 'pip install ".[test]" && pytest'


def test_listings_name_what_is_shipped_in_aligned_columns(capsys):
    """Humanoid names ("simple_humanoid-walk") are long: every column still lines up."""
    assert main(["controllers"]) == 0
    listed = capsys.readouterr().out
    for name in bc.available_controllers():
        assert re.search(rf"^{re.escape(name)}\s", listed, re.MULTILINE)
    assert _first_column(listed) == bc.available_controllers()
    assert main(["robots"]) == 0
    robots = capsys.readouterr().out
    assert "five_link" in robots and "29.810" in robots  # 14.79 + 2·(5.28 + 2.23) kg
    assert _first_column(robots) == list(bc.model.shipped_robot_specs())
    assert main(["scenarios"]) == 0
    scenarios = capsys.readouterr().out
    assert _first_column(scenarios) == list(bc.scenarios.shipped_scenarios())
    assert max(map(len, bc.scenarios.shipped_scenarios())) > 12  # the old fixed width


def _first_column(printed: str) -> list[str]:
    """The first column of an aligned listing, checked: every cell inside its column.

    The rule of dashes under the header marks the columns; between two columns
    every line has spaces only.
    """
    header, rule, *rows = printed.rstrip("\n").splitlines()
    spans = [(m.start(), m.end()) for m in re.finditer(r"-+", rule)]
    for line in [header, *rows]:
        for (_, end), (start, _) in itertools.pairwise(spans):
            assert line[end:start] == " " * (start - end), line
        assert line[spans[-1][0] - 1] == " " and line[spans[-1][0]] != " ", line
    return [line[: spans[0][1]].rstrip() for line in rows]


def test_bad_input_returns_2_with_the_problem(capsys):
    assert main(["run", "no-such-scenario"]) == 2
    assert "no-such-scenario" in capsys.readouterr().err
    assert main(["run", "paper", "--controller", "nope"]) == 2
    assert "anftsm" in capsys.readouterr().err  # lists what exists
    with pytest.raises(SystemExit) as info:
        main(["frobnicate"])
    assert info.value.code == 2


@pytest.mark.slow
def test_run_writes_metrics_report_and_figures(tmp_path, capsys, undrawn_figures):
    out = tmp_path / "run"
    assert main(["run", "paper", "--out", str(out), "--controller", "ctc", "--no-animation"]) == 0
    printed = capsys.readouterr().out
    assert "steps completed" in printed and str(out) in printed
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["controller"] == "ctc" and summary["steps_completed"] == 1
    assert (out / "report.md").read_text().startswith("# paper: ctc")
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"fig2_joint_angles.png", "fig5_stick_figure.png", "fig9_torques.png",
            "zmp.png", "contact_forces.png"} <= figures  # fmt: skip
    loaded = bc.Trajectory.load(out / "trajectory.npz")
    assert loaded.record.controller.name == "ctc"
    # The same run on a physical floor, side by side in the report.
    physical = json.loads((out / "physical" / "metrics.json").read_text())
    assert physical["contact_model"] == "frictional" and physical["controller"] == "ctc"
    report = (out / "report.md").read_text()
    section = report.split("## On a physical floor", 1)[1].split("\n## ", 1)[0]
    summary_line = summary["verdict"]
    assert f"| verdict | {summary_line} | {physical['verdict']} |" in section
    assert "physics NOT respected (tension" in summary_line  # the paper's ground pulls


def test_paper_on_a_frictional_floor_ends_honestly_and_says_what_happened(tmp_path, capsys):
    """Without the layer, the paper's start rolls the stance foot: ANFTSM falls at 0.21 s."""
    out = tmp_path / "physical"
    code = main(["run", "paper", "--plant", "frictional", "--out", str(out), "--no-animation",
                 "--no-figures"])  # fmt: skip
    printed = capsys.readouterr().out.splitlines()
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["contact_model"] == "frictional" and summary["torque_limits_applied"]
    assert summary["outcome"] == "fell" and code == 1
    assert summary["sim_time"] == pytest.approx(0.21, abs=0.01)
    # The verdict comes first, right after the line naming the output folder.
    notes = [line for line in printed if line.startswith("note:")]
    assert printed[len(notes)].startswith("bipedctl run:")
    assert (
        printed[len(notes) + 1].startswith("verdict: fell, 0 steps;")
        and "(frictional plant)" in printed[len(notes) + 1]
    )
    report = (out / "report.md").read_text()
    assert "## Verdict" in report and f"fell ({summary['fall_reason']})" in report
    assert "What happened, in order" in report and "rolls (a sole point lifts)" in report


def test_a_plugin_controller_by_module_path_walks_and_returns_0(tmp_path):
    """Exit 0 means walked (a fall returns 1: the frictional test above)."""
    code = main(["run", "paper", "--out", str(tmp_path / "r"), "--no-animation", "--no-figures",
                 "--controller", "plugin_controller:MyController"])  # fmt: skip
    summary = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert summary["controller"] == "MyController" and summary["outcome"] == "walked"
    assert code == 0


def test_metrics_files_are_standard_json_without_infinity():
    """A virtual ankle's unbounded limit is null: strict parsers refuse Infinity and NaN."""
    from bipedctl.outputs.artifacts import strict_json

    def refuse(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    text = strict_json({"limits": [150.0, float("inf")], "x": {"y": float("nan")}, "n": 3})
    assert json.loads(text, parse_constant=refuse) == {
        "limits": [150.0, None],
        "x": {"y": None},
        "n": 3,
    }


@pytest.mark.slow
def test_compare_writes_one_table_for_all_controllers(tmp_path, capsys, undrawn_figures):
    out = tmp_path / "cmp"
    assert main(["compare", "paper", "--controllers", "ctc,pd", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    table = (out / "comparison.md").read_text()
    assert "| ctc |" in table and "| pd |" in table
    rows = json.loads((out / "comparison.json").read_text())
    assert set(rows) == {"ctc", "pd"}
    assert rows["ctc"]["valid"] is False  # the ideal plant's paper step pulls on a foot
    assert "* **ctc** not physically valid: tension" in table
    # The terminal gets plain text: no Markdown escapes or bold, the same verdicts.
    assert "\\" not in printed and "**" not in printed and "| ctc |" not in printed
    assert "* ctc not physically valid: friction: friction use max |F_x|/(μ F_z)" in printed
    verdicts = {name: json.loads((out / f"metrics-{name}.json").read_text())["verdict"]
                for name in ("ctc", "pd")}  # fmt: skip
    assert verdicts["ctc"].startswith("walked, 1 step; physics NOT respected (tension")
    lines = printed.split("Verdict and margins:\n", 1)[1].split("\n\n", 1)[0].splitlines()
    header, rule, *body = lines
    spans = [(m.start(), m.end()) for m in re.finditer(r"-+", rule)]
    assert [header[a:b].strip() for a, b in spans][-1] == "verdict"
    assert [line[: spans[0][1]].strip() for line in body] == ["ctc", "pd"]
    for line in body:
        name = line[: spans[0][1]].strip()
        gaps = [line[b:a] for (_, b), (a, _) in itertools.pairwise(spans)]
        assert all(gap == "  " for gap in gaps), line  # every cell inside its column
        assert line[spans[-1][0] :] == verdicts[name]
        for a, b in spans[1:-1]:  # numbers, right-aligned
            assert line[a:b] == line[a:b].rjust(b - a) and line[b - 1] != " "


def test_compare_on_a_physical_floor_says_why_a_controller_failed(
    tmp_path, capsys, undrawn_figures
):
    out = tmp_path / "cmp"
    code = main(["compare", "paper", "--plant", "frictional", "--out", str(out),
                 "--controllers", "ctc,plugin_controller:MyController"])  # fmt: skip
    assert code == 0
    rows = json.loads((out / "comparison.json").read_text())
    failed = "plugin_controller:MyController"
    assert rows[failed]["outcome"] == "fell"
    table = (out / "comparison.md").read_text()
    assert f"* **{failed}** fell at t =" in table
    assert "  * first:" in table  # what happened first, with its time
    assert (out / "overlay_errors.png").is_file()


def test_urdf_from_table_writes_a_loadable_robot_and_refuses_a_bad_table(tmp_path, capsys):
    from bipedctl.model.robot import shipped_robots_dir

    table = shipped_robots_dir() / "tables" / "rabbit.table.toml"
    out = tmp_path / "r.urdf"
    assert main(["urdf", "from-table", str(table), "-o", str(out)]) == 0
    assert bc.load_robot(out.with_suffix(".toml")).total_mass_kg == pytest.approx(32.0)
    bad = tmp_path / "bad.table.toml"
    bad.write_text(table.read_text().replace("length_m = 0.4", "length_m = -0.4", 1))
    assert main(["urdf", "from-table", str(bad), "-o", str(tmp_path / "b.urdf")]) == 2
    assert "length" in capsys.readouterr().err


def test_gait_on_another_robot_uses_its_legs_and_says_what_it_assumes(capsys):
    assert main(["gait", "--robot", "bolt", "--leg-length-rule"]) == 0
    printed = capsys.readouterr().out
    assert "feasibility: OK" in printed and "virtual-ankle assumption" in printed
    assert "step_length_m=0.36" in printed  # 0.90 × (0.2 + 0.2) m
    # R1's absolute numbers (0.6 m hip height) are out of reach for 0.4 m legs.
    assert main(["gait", "--robot", "bolt"]) == 1


@pytest.fixture(scope="module")
def new_user_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`bipedctl run` with no argument, from an empty folder: the run folder it writes."""
    here = tmp_path_factory.mktemp("new-user")
    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.chdir(here)
        assert main(["run"]) == 0
    (out,) = (here / "runs").iterdir()
    return out


@pytest.mark.slow
def test_readme_main_command_as_a_new_user_produces_every_listed_file(new_user_run):
    """`bipedctl run` with no argument, from an empty folder, writes what the README lists."""
    listed = re.findall(r"^\* `([^`]+)`", README.read_text().split("## Command line")[0], re.M)
    assert {
        "metrics.json",
        "trajectory.npz",
        "report.md",
        "figures/",
        "animation.html",
        "physical/",
    } <= set(listed)
    out = new_user_run
    assert out.name.startswith("paper-")
    for name in listed:
        path = out / name
        assert path.exists(), name
        if name == "figures/":
            assert len(list(path.glob("*.png"))) >= 9
        elif name == "physical/":  # the companion run on a physical floor
            assert {"metrics.json", "trajectory.npz"} <= {f.name for f in path.iterdir()}
        else:
            assert path.stat().st_size > 0
    html = (out / "animation.html").read_text()
    assert "<script" in html and "http://" not in html.replace("http://www.w3.org", "")


def test_command_line_overrides_are_checked_before_anything_runs(tmp_path, capsys):
    assert main(["run", "paper", "--steps", "0", "--out", str(tmp_path / "a")]) == 2
    assert "simulation.steps = 0" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    assert main(["compare", "paper", "--controllers", "ctc,zzz", "--out", str(tmp_path / "b")]) == 2
    captured = capsys.readouterr()
    assert "zzz" in captured.err and "[1/2]" not in captured.out


def test_default_output_folders_never_overwrite_a_previous_run(tmp_path, monkeypatch):
    from bipedctl.outputs import run_folder

    monkeypatch.setattr(run_folder.time, "strftime", lambda fmt: "20261213-040000")  # same second
    first = run_folder.claim_run_folder(None, "paper", root=tmp_path)
    second = run_folder.claim_run_folder(None, "paper", root=tmp_path)
    assert first.is_dir() and second == first.with_name(first.name + "-2")


@pytest.mark.slow
def test_report_tables_keep_their_columns(new_user_run):
    """Every row of a Markdown table in report.md has as many cells as its header."""
    report = (new_user_run / "report.md").read_text()
    for table in re.findall(r"((?:^\|.*\|$\n?)+)", report, re.M):
        rows = [re.split(r"(?<!\\)\|", line)[1:-1] for line in table.strip().splitlines()]
        assert len({len(row) for row in rows}) == 1, table
