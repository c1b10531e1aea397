"""Animations: the geometry follows Eq. 1's signs, and a GIF (from a result or a run CSV)
has the expected frames."""

import dataclasses
import math
import re

import numpy as np
import pytest

from heli3dof.animation import Track, animate, frame_times, geometry
from heli3dof.cli import main
from heli3dof.controllers import make_controller
from heli3dof.errors import ConfigError
from heli3dof.model.params import HeliParams
from heli3dof.scenario import preset

PIL = pytest.importorskip("PIL.Image")


def test_geometry_lengths_and_signs():
    p = HeliParams()
    g = geometry(p, 0.0, 0.0, 0.0)
    assert np.allclose(g["rotor_end"], [p.L_a, 0, 0]) and np.allclose(
        g["counterweight"], [-p.L_w, 0, 0]
    )
    assert np.allclose(g["thrust"], [0, 0, 1]) and np.linalg.norm(
        g["front"] - g["back"]
    ) == pytest.approx(p.L_h)
    up = geometry(p, 0.3, 0.0, 0.0)
    assert up["rotor_end"][2] == pytest.approx(p.L_a * math.sin(0.3))  # elevation raises the rotors
    tilted = geometry(p, 0.0, 0.0, 0.2)
    assert tilted["front"][2] > tilted["back"][2]  # θ > 0 raises the front rotor
    assert tilted["thrust"][1] > 0  # and the thrust pushes towards +ψ (Eq. 1b: sin θ · u1)
    assert geometry(p, 0.0, math.pi / 2, 0.0)["rotor_end"] == pytest.approx(
        [0, p.L_a, 0], abs=1e-12
    )


def test_frame_times():
    assert frame_times(2.0, 5.0, 1.0).tolist() == pytest.approx(
        [0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0]
    )
    assert len(frame_times(2.0, 5.0, 2.0)) == 6


@pytest.mark.slow  # renders a GIF and an HTML animation (≈ 10 s)
def test_a_gif_of_a_run_has_one_frame_per_frame_time(tmp_path):
    s = dataclasses.replace(
        preset("disturbances"), duration=4.5, controller=make_controller("adaptive-robust")
    )
    result = s.run()
    path = animate(result, tmp_path / "run.gif", fps=2, speed=1.0, dpi=40)
    assert path.stat().st_size > 1000
    with PIL.open(path) as im:
        assert im.n_frames == len(frame_times(4.5, 2, 1.0)) == 10
    html = animate(result, tmp_path / "run.html", fps=1, speed=1.5, dpi=30)
    assert "<html" in html.read_text().lower() or "animation" in html.read_text().lower()
    with pytest.raises(ConfigError, match="suffix"):
        animate(result, tmp_path / "run.avi")


def test_a_run_csv_animates_with_its_summary(tmp_path, capsys):
    args = [
        "run",
        "nominal",
        "--controller",
        "pid",
        "--set",
        "duration=1.5",
        "--out",
        str(tmp_path),
    ]
    assert main(args) == 0
    track = Track.from_csv(tmp_path / "nominal-pid.csv")
    assert track.title == "nominal [pid]" and track.t[-1] == pytest.approx(1.5)
    assert main(["animate", str(tmp_path / "nominal-pid.csv"), "--out", str(tmp_path / "a.gif"),
                 "--fps", "2", "--dpi", "30"]) == 0  # fmt: skip
    with PIL.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 4
    with pytest.raises(ConfigError, match="not a heli3dof run CSV"):
        (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
        Track.from_csv(tmp_path / "bad.csv")


def test_mp4_without_ffmpeg_says_so(tmp_path, monkeypatch):
    import shutil

    from heli3dof.errors import Heli3dofError

    monkeypatch.setattr(shutil, "which", lambda name: None)
    result = dataclasses.replace(preset("nominal"), duration=0.5).run()
    with pytest.raises(Heli3dofError, match="needs ffmpeg"):
        animate(result, tmp_path / "run.mp4", fps=2, dpi=20)
    assert not list(tmp_path.iterdir())


def _short_track(duration=1.0):
    result = dataclasses.replace(preset("nominal"), duration=duration).run()
    return Track.from_result(result)


def test_blitted_frames_are_the_full_redraw():
    # Two implementations of one frame: the blitted frame (still parts drawn once) and a
    # full redraw of the FuncAnimation's frame.
    from heli3dof.animation import build, frames

    track = _short_track()
    blitted = list(frames(track, fps=4, dpi=30))
    fig, anim = build(track, fps=4, dpi=30)
    assert len(blitted) == len(frame_times(1.0, 4, 1.0)) == 5
    for k in (0, 2, 4):
        anim._func(k)
        fig.canvas.draw()
        full = np.asarray(fig.canvas.buffer_rgba())[..., :3]
        assert full.shape == blitted[k].shape
        # only where a moving part crosses a still one (drawn on top of it here)
        assert np.mean(np.any(full != blitted[k], axis=-1)) < 0.01, k
    assert np.any(blitted[0] != blitted[4])  # the helicopter moved


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"fps": 1e12}, "--fps 1e+12 with --speed 1 gives"),
        ({"fps": 10000}, "at most 5000"),
        ({"speed": 1e-300}, "lower --fps or raise --speed"),
        ({"fps": float("nan")}, "--fps must be a finite number > 0"),
        ({"speed": -1}, "--speed must be a finite number > 0"),
        ({"dpi": 0}, "--dpi must be an integer in 10..400"),
        ({"dpi": -10}, "--dpi must be an integer"),
        ({"dpi": 100000}, "--dpi must be an integer"),
        ({"dpi": 400, "fps": 200}, "G pixels"),
        ({"quality": "best"}, "animation quality"),
    ],
)
def test_hostile_options_are_refused_before_drawing(tmp_path, options, needle):
    track = _short_track(2.0)
    with pytest.raises(ConfigError, match=re.escape(needle)):
        animate(track, tmp_path / "a.gif", **options)
    assert not list(tmp_path.iterdir())


def _csv(tmp_path, edit):
    out = tmp_path / "run"
    assert main(["run", "nominal", "--set", "duration=0.5", "--out", str(out)]) == 0
    path = out / "nominal-adaptive.csv"
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    edit(header, rows)
    path.write_text("\n".join([",".join(header), *(",".join(r) for r in rows)]) + "\n")
    return path


@pytest.mark.parametrize(
    ("column", "value", "needle"),
    [
        ("t", "nan", "column t must be finite"),
        ("t", "inf", "column t must be finite"),
        ("t", "-1", "column t must be finite, >= 0 and increasing"),
        ("theta", "nan", "non-finite values in column theta (line 12)"),
        ("F_front", "inf", "non-finite values in column F_front"),
    ],
)
def test_hostile_csv_is_refused(tmp_path, column, value, needle):
    def edit(header, rows):
        rows[10][header.index(column)] = value

    path = _csv(tmp_path, edit)
    with pytest.raises(ConfigError, match=re.escape(needle)):
        Track.from_csv(path)


def test_huge_times_are_refused_by_the_frame_cap(tmp_path):
    def edit(header, rows):
        rows[-1][header.index("t")] = "1e300"

    with pytest.raises(ConfigError, match="frames for a 1e"):
        animate(_csv(tmp_path, edit), tmp_path / "a.gif")


def test_a_fifo_or_a_folder_is_refused_without_hanging(tmp_path):
    import os

    fifo = tmp_path / "run.csv"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="is not a regular file"):
        animate(fifo, tmp_path / "a.gif")  # would block forever in open()
    (tmp_path / "out.gif").mkdir()
    with pytest.raises(ConfigError, match="is a folder"):
        animate(_short_track(), tmp_path / "out.gif")
    assert main(["animate", "nominal", "--out", str(tmp_path)]) == 2


def test_html_embeds_every_frame(tmp_path):
    # matplotlib's to_jshtml drops frames past its 20 MB embed limit, silently; ours embeds
    # all of them (the count is bounded by MAX_FRAMES).
    track = _short_track(1.5)
    path = animate(track, tmp_path / "a.html", fps=6, dpi=20)
    text = path.read_text()
    n = len(frame_times(1.5, 6, 1.0))
    assert text.count('"/9j/') == n  # one base64 JPEG per frame
    assert f'max="{n - 1}"' in text


def test_progress_reaches_every_frame(tmp_path):
    import io

    stream = io.StringIO()
    animate(_short_track(), tmp_path / "a.gif", fps=4, dpi=20, progress=stream)
    shown = stream.getvalue()
    assert shown.endswith("5 frames 100 %\n") and "  0 %" in shown
    with PIL.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 5
