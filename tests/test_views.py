"""The compare figure (a shared y-scale per row, titles apart, a zoom inset at a loss of
control) and the sweep summary's worst runs and failures with their export commands."""

import csv
import dataclasses
import shlex

import numpy as np
import pytest

from heli3dof.cli import main
from heli3dof.controllers import make_controller
from heli3dof.plots import comparison_figure
from heli3dof.scenario import load, preset


def test_compare_figure_shares_rows_keeps_titles_apart_and_zooms_on_a_loss():
    base = dataclasses.replace(preset("disturbances"), duration=6.0)
    results = {n: dataclasses.replace(base, controller=make_controller(n)).run()
               for n in ("adaptive", "pid", "adaptive-robust")}  # fmt: skip
    assert not results["adaptive"].success and results["adaptive-robust"].success
    fig = comparison_figure(results, title="disturbances")
    fig.canvas.draw()
    grid = np.array([ax for ax in fig.axes if ax.get_subplotspec() is not None]).reshape(2, 3)
    for row in grid:
        assert len({ax.get_ylim() for ax in row}) == 1  # one y-scale per row
    # the kept run sets the scale: the diverging runs do not flatten it
    assert grid[0, 0].get_ylim()[1] < 2.0
    insets = [len(ax.child_axes) for ax in grid[0]]
    assert insets == [1, 1, 0]  # a zoom on each loss of control, none on the kept run
    renderer = fig.canvas.get_renderer()
    boxes = [ax.title.get_window_extent(renderer) for ax in grid[0]]
    boxes.append(fig._suptitle.get_window_extent(renderer))
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b)
    for ax in grid[0]:  # every title sits above its axes
        assert ax.title.get_window_extent(renderer).y0 >= ax.get_window_extent(renderer).y1 - 1


@pytest.mark.slow
def test_sweep_summary_lists_worst_runs_and_failures_with_working_commands(tmp_path, capsys):
    spec = tmp_path / "mc.toml"
    spec.write_text(
        'name = "mc"\ncontrollers = ["adaptive", "adaptive-robust"]\nruns = 6\nseed = 5\n'
        '[scenario]\nbase = "disturbances"\nduration = 6.0\n'
        '[vary]\n"disturbances.jumps[0].value" = { uniform = [0.1, 1.0] }\n'
    )
    out = tmp_path / "out"
    argv = ["sweep", str(spec), "--out", str(out), "--quiet", "--set", "x0.eps=0.01"]
    assert main([*argv, "--no-figures"]) == 0
    capsys.readouterr()
    worst = list(csv.DictReader((out / "worst.csv").open()))
    failures = list(csv.DictReader((out / "failures.csv").open()))
    from heli3dof.sweep import read_rows

    rows = read_rows(out).to_pandas()
    lost = rows[~rows["success"]]
    assert len(failures) == len(lost) > 0  # every failure
    assert {(f["controller"], int(f["run"])) for f in failures} == set(
        zip(lost["controller"], lost["run"], strict=True)
    )
    for name in ("adaptive", "adaptive-robust"):
        mine = [float(w["sigma_e"]) for w in worst if w["controller"] == name]
        kept = rows[(rows["controller"] == name) & rows["success"]]["sigma_e"]
        assert mine == sorted(kept, reverse=True)[:10]
    md = (out / "summary.md").read_text()
    assert "## Worst 10 runs per controller" in md and "## Failures" in md
    # each command prints a scenario that reruns its row exactly (the --set is in spec.toml)
    for item in (failures[0], worst[0]):
        args = shlex.split(item["command"])
        assert args[:2] == ["heli3dof", "sweep"]
        assert main(args[1:]) == 0
        path = tmp_path / "row.toml"
        path.write_text(capsys.readouterr().out)
        scenario = load(path)
        assert scenario.x0[0] == 0.01
        result = scenario.run()
        row = rows[(rows["controller"] == item["controller"]) & (rows["run"] == int(item["run"]))]
        assert result.success == bool(row["success"].iloc[0])
        assert result.message == row["message"].iloc[0]
        assert result.metrics()["sigma_e"] == pytest.approx(row["sigma_e"].iloc[0], rel=1e-12)
