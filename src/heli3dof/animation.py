"""Animations of a run: a 3-D view of the helicopter beside its errors and rotor forces.

The view draws the arm (pivot to rotors, length L_a, at elevation ε and travel ψ), the
counterweight (L_w behind the pivot), the pitching body (L_h between the rotors, tilted by θ
about the arm), both rotors with thrust arrows scaled by their forces, and the reference as
a ghost (ε*, ψ*, θ*). Two panels beside it show the tracking errors and the rotor forces
with a moving time cursor. ``animate`` takes a ``SimResult`` or a run's CSV (with the JSON
summary beside it, when there is one, for the plant's lengths) and writes a GIF (Pillow),
an MP4 (ffmpeg, when installed) or an HTML page (``to_jshtml``). A pure consumer, like
``plots``: it never simulates, and draws on an Agg canvas.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import IO, cast

import numpy as np
from matplotlib.animation import FuncAnimation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .errors import ConfigError, Heli3dofError
from .io import atomic_write
from .model.params import HeliParams

FORMATS = (".gif", ".mp4", ".html")
#: Colours: the helicopter, the reference ghost, front and back rotors' thrust.
BODY, GHOST, FRONT, BACK = "0.15", "C0", "C3", "C2"


@dataclass(frozen=True)
class Track:
    """What an animation shows: times t (n,) [s], states x (n, 6), reference angles
    ε*, ψ* (n, 2) and θ* (n,) [rad], errors (n, 3) [rad], rotor forces (n, 2) [N], the plant
    (its lengths), a title and the time control was lost (None if kept)."""

    t: np.ndarray
    x: np.ndarray
    ref: np.ndarray
    theta_star: np.ndarray
    errors: np.ndarray
    forces: np.ndarray
    plant: HeliParams
    title: str
    t_fail: float | None = None

    @classmethod
    def from_result(cls, result) -> Track:
        from .model.params import forces_from_inputs

        f_front, f_back = forces_from_inputs(result.u[:, 0], result.u[:, 1])
        theta_star = result.signals.get("theta_star", np.zeros_like(result.t))
        title = f"{result.info.scenario} [{result.info.controller_name}]"
        return cls(result.t, result.x, result.ref[:, :2], theta_star, result.errors,
                   np.column_stack([f_front, f_back]), result.info.plant, title,
                   result.t_fail)  # fmt: skip

    @classmethod
    def from_csv(cls, path) -> Track:
        """A run's CSV (``heli3dof run --out``); the JSON summary of the same name, if
        present, gives the plant, the title and t_fail."""
        path = Path(path)
        if not path.is_file():  # a FIFO or a device would block or never end
            what = "does not exist" if not path.exists() else "is not a regular file"
            raise ConfigError(f"{path}: {what}; give a run CSV (heli3dof run --out)")
        try:
            with path.open(encoding="utf-8") as fh:
                header = fh.readline().strip().split(",")
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{path}: not a heli3dof run CSV ({exc})") from None
        col = {name: i for i, name in enumerate(header)}
        need = ["t", "eps", "psi", "theta", "deps", "dpsi", "dtheta", "eps_ref", "psi_ref",
                "e_eps", "e_psi", "e_theta", "F_front", "F_back"]  # fmt: skip
        missing = [c for c in need if c not in col]
        if missing or data.shape[0] < 2:
            raise ConfigError(f"{path}: not a heli3dof run CSV (missing {missing or 'rows'})")
        t = data[:, col["t"]]
        if not (np.all(np.isfinite(t)) and t[0] >= 0 and np.all(np.diff(t) > 0)):
            raise ConfigError(f"{path}: column t must be finite, >= 0 and increasing (a run's "
                              "sample times)")  # fmt: skip
        shown = [c for c in need[1:] if not np.all(np.isfinite(data[:, col[c]]))]
        if shown:
            row = int(np.argmax(~np.isfinite(data[:, col[shown[0]]]))) + 2
            raise ConfigError(
                f"{path}: non-finite values in column {shown[0]} (line {row})"
                + (f" and {len(shown) - 1} more" if len(shown) > 1 else "")
            )
        plant, title, t_fail = HeliParams(), path.stem, None
        summary = path.with_suffix(".json")
        if summary.is_file():
            try:
                info = json.loads(summary.read_text(encoding="utf-8"))
                plant = HeliParams(**info["plant"])
                title = f"{info['scenario']} [{info['controller']}]"
                t_fail = info.get("t_fail")
            except (ValueError, KeyError, TypeError, ConfigError):
                pass

        def c(*names):
            return data[:, [col[n] for n in names]]

        theta_star = data[:, col["theta_star"]] if "theta_star" in col else np.zeros(len(data))
        return cls(data[:, 0], c(*need[1:7]), c("eps_ref", "psi_ref"), theta_star,
                   c("e_eps", "e_psi", "e_theta"), c("F_front", "F_back"), plant, title,
                   t_fail)  # fmt: skip


def geometry(plant: HeliParams, eps: float, psi: float, theta: float) -> dict[str, np.ndarray]:
    """Points [m] of the helicopter at (ε, ψ, θ), the pivot at the origin and z up: the arm
    ends ``rotor_end`` and ``counterweight``, the rotors ``front`` and ``back``, and
    ``thrust`` (the rotors' common thrust direction, a unit vector). A positive θ raises
    the front rotor; its thrust then pushes the arm towards positive ψ, as in Eq. 1b."""
    ce, se, cp, sp = math.cos(eps), math.sin(eps), math.cos(psi), math.sin(psi)
    arm = np.array([ce * cp, ce * sp, se])
    side = np.array([-sp, cp, 0.0])  # the direction of increasing ψ
    up = np.cross(arm, side)
    ct, st = math.cos(theta), math.sin(theta)
    thrust = ct * up + st * side
    body = ct * side - st * up  # from the front rotor to the back rotor
    end = plant.L_a * arm
    half = 0.5 * plant.L_h * body
    return {"rotor_end": end, "counterweight": -plant.L_w * arm, "front": end - half,
            "back": end + half, "thrust": thrust}  # fmt: skip


def frame_times(t_end: float, fps: float, speed: float) -> np.ndarray:
    """Run times [s] of the frames: every speed/fps seconds of the run from 0 to t_end."""
    step = speed / fps
    return np.arange(int(math.floor(t_end / step + 1e-9)) + 1) * step


def _segment(line, a, b) -> None:
    line.set_data_3d([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])


#: Frames one animation may have (a 20 s run at the default 10 fps has 201): more is refused,
#: naming --fps and --speed, before anything is drawn.
MAX_FRAMES = 5000
#: Resolution bounds [dots per inch] of the 10 × 5 inch figure, and the pixels all frames
#: together may hold in memory (a GIF keeps every frame until it is written).
DPI_RANGE = (10, 400)
MAX_PIXELS = 2.0e9
#: Size/quality presets: frames per second of video and resolution [dpi]. ``--quality``
#: picks one; ``--fps`` and ``--dpi`` override its parts.
QUALITY = {"draft": (8.0, 60), "normal": (10.0, 80), "high": (25.0, 110)}
FIG_SIZE = (10.0, 5.0)


def check_options(duration: float, fps: float, speed: float, dpi) -> int:
    """The number of frames of an animation of ``duration`` [s], after checking ``fps``,
    ``speed`` and ``dpi`` (ConfigError naming the option and what is valid)."""
    for name, value in (("fps", fps), ("speed", speed)):
        real = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if not (real and math.isfinite(value) and value > 0):
            shown = f"{value:g}" if real else repr(value)
            raise ConfigError(f"--{name} must be a finite number > 0, got {shown}")
    fps, speed = float(fps), float(speed)
    if isinstance(dpi, bool) or not isinstance(dpi, int | np.integer) or not (
            DPI_RANGE[0] <= dpi <= DPI_RANGE[1]):  # fmt: skip
        raise ConfigError(f"--dpi must be an integer in {DPI_RANGE[0]}..{DPI_RANGE[1]}, "
                          f"got {dpi!r}")  # fmt: skip
    frames = duration * fps / speed + 1.0
    if not frames <= MAX_FRAMES:
        raise ConfigError(
            f"--fps {fps:g} with --speed {speed:g} gives {frames:.3g} frames for a "
            f"{duration:g} s run; at most {MAX_FRAMES} (lower --fps or raise --speed)"
        )
    pixels = int(frames) * (FIG_SIZE[0] * dpi) * (FIG_SIZE[1] * dpi)
    if pixels > MAX_PIXELS:
        raise ConfigError(
            f"--dpi {dpi} with {int(frames)} frames needs {pixels / 1e9:.3g} G pixels; at most "
            f"{MAX_PIXELS / 1e9:g} G (lower --dpi or --fps, or raise --speed)"
        )
    return int(frames)


def _scene(track: Track, fps: float, speed: float, dpi: int, force_scale: float | None):
    """(figure, update(k) -> the artists it changed, frame times [s])."""
    fig = Figure(figsize=FIG_SIZE, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0))
    ax3 = fig.add_subplot(grid[:, 0], projection="3d")
    ax_e = fig.add_subplot(grid[0, 1])
    ax_f = fig.add_subplot(grid[1, 1], sharex=ax_e)
    p = track.plant
    reach = max(p.L_a, p.L_w) + 0.5 * p.L_h
    ax3.set(xlim=(-reach, reach), ylim=(-reach, reach), zlim=(-0.7 * reach, 0.7 * reach),
            xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")  # fmt: skip
    ax3.set_box_aspect((1.0, 1.0, 0.7))
    ax3.view_init(elev=22, azim=-60)
    ax3.plot([0, 0], [0, 0], [-0.7 * reach, 0], color="0.6", lw=3)  # the stand
    # hover thrust per rotor drawn 0.2 reach long; arrows capped at 0.6 reach
    hover = max(abs(0.5 * p.hover_thrust), 1e-9)
    scale = force_scale or 0.2 * reach / hover
    cap = 0.6 * reach

    def parts(style: dict, arrows: bool):
        out = {
            "arm": ax3.plot([], [], [], lw=3, **style)[0],
            "body": ax3.plot([], [], [], lw=4, **style)[0],
            "weight": ax3.plot([], [], [], "o", ms=9, **style)[0],
            "rotors": ax3.plot([], [], [], "o", ms=6, **style)[0],
        }
        if arrows:
            out["front"] = ax3.plot([], [], [], color=FRONT, lw=2.5, label="front thrust")[0]
            out["back"] = ax3.plot([], [], [], color=BACK, lw=2.5, label="back thrust")[0]
        return out

    ghost = parts({"color": GHOST, "alpha": 0.35, "ls": "--"}, arrows=False)
    heli = parts({"color": BODY}, arrows=True)
    ax3.legend(loc="upper left", fontsize=7)
    stamp = ax3.text2D(0.02, 0.02, "", transform=ax3.transAxes, fontsize=9)

    labels = (r"$e_\epsilon$", r"$e_\psi$", r"$e_\theta$")
    for i in range(3):
        ax_e.plot(track.t, track.errors[:, i], lw=1.0, color=f"C{i}", label=labels[i])
    ax_e.set_ylabel("error [rad]")
    ax_e.legend(fontsize=7, ncol=3, loc="upper right")
    ax_f.plot(track.t, track.forces[:, 0], color=FRONT, lw=1.0, label=r"$F_f$")
    ax_f.plot(track.t, track.forces[:, 1], color=BACK, lw=1.0, label=r"$F_b$")
    ax_f.set(ylabel="rotor force [N]", xlabel="time [s]")
    ax_f.legend(fontsize=7, ncol=2, loc="upper right")
    cursors = [ax.axvline(0.0, color="k", lw=0.9) for ax in (ax_e, ax_f)]
    for ax in (ax_e, ax_f):
        ax.grid(True, alpha=0.3)
        ax.set_xlim(track.t[0], track.t[-1])
        if track.t_fail is not None:
            ax.axvline(track.t_fail, color="crimson", lw=1.0, ls=":")
    lost = "" if track.t_fail is None else f"  (lost control at {track.t_fail:.2f} s)"
    fig.suptitle(track.title + lost, fontsize=10)
    times = frame_times(float(track.t[-1] - track.t[0]), fps, speed) + track.t[0]
    changing = [*ghost.values(), *heli.values(), *cursors, stamp]

    def pose(lines, eps, psi, theta, forces=None):
        g = geometry(p, eps, psi, theta)
        _segment(lines["arm"], g["counterweight"], g["rotor_end"])
        _segment(lines["body"], g["front"], g["back"])
        w = g["counterweight"]
        lines["weight"].set_data_3d([w[0]], [w[1]], [w[2]])
        lines["rotors"].set_data_3d(*np.column_stack([g["front"], g["back"]]))
        if forces is not None:
            for key, force in zip(("front", "back"), forces, strict=True):
                length = float(np.clip(scale * force, -cap, cap))
                _segment(lines[key], g[key], g[key] + length * g["thrust"])

    def update(k):
        i = min(int(np.searchsorted(track.t, times[k] - 1e-9)), track.t.size - 1)
        pose(ghost, track.ref[i, 0], track.ref[i, 1], track.theta_star[i])
        pose(heli, track.x[i, 0], track.x[i, 1], track.x[i, 2], forces=track.forces[i])
        for c in cursors:
            c.set_xdata([track.t[i], track.t[i]])
        stamp.set_text(f"t = {track.t[i]:5.2f} s")
        return changing

    return fig, update, times


def build(track: Track, *, fps: float = 10.0, speed: float = 1.0, dpi: int = 80,
          force_scale: float | None = None) -> tuple[Figure, FuncAnimation]:  # fmt: skip
    """The figure and its ``FuncAnimation`` (one frame per ``frame_times``, for a notebook);
    thrust arrows are ``force_scale`` [m/N] long (default: the hover thrust per rotor a
    fifth of the view), capped at 0.6 of the arm's reach."""
    check_options(float(track.t[-1] - track.t[0]), fps, speed, dpi)
    fig, update, times = _scene(track, float(fps), float(speed), dpi, force_scale)
    anim = FuncAnimation(fig, update, frames=len(times), interval=1000.0 / fps, blit=False,
                         repeat=False)  # fmt: skip
    return fig, anim


def frames(track: Track, *, fps: float = 10.0, speed: float = 1.0, dpi: int = 80,
           force_scale: float | None = None):  # fmt: skip
    """The frames as RGB arrays (height, width, 3), drawn by blitting: the still parts (axes,
    curves, labels) are drawn once, each frame redraws only the helicopter, its ghost, the
    cursors and the time stamp (≈ 20× faster than a full redraw)."""
    check_options(float(track.t[-1] - track.t[0]), fps, speed, dpi)
    fig, update, times = _scene(track, float(fps), float(speed), dpi, force_scale)
    changing = update(0)
    for artist in changing:
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for k in range(len(times)):
        canvas.restore_region(background)
        for artist in update(k):
            fig.draw_artist(artist)
        yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


class _Progress:
    """ "heli3dof: animating N frames  42 %" on ``stream``, rewritten in place (nothing when
    ``stream`` is None)."""

    def __init__(self, stream, total: int, what: str):
        self.stream, self.total, self.what, self.shown = stream, total, what, -1

    def __call__(self, done: int) -> None:
        percent = 100 * done // max(1, self.total)
        if self.stream is None or percent == self.shown:
            return
        self.shown = percent
        print(f"\rheli3dof: {self.what} {self.total} frames {percent:3d} %", end="",
              file=self.stream, flush=True)  # fmt: skip

    def close(self) -> None:
        """End the line, also when the animation stops half-way (an error, Ctrl-C)."""
        if self.stream is not None and self.shown >= 0:
            print(file=self.stream, flush=True)
            self.shown = -1


def _gif(images, path: Path, fps: float, progress) -> None:
    from PIL import Image

    images = iter(images)
    first_rgb = next(images)
    # One palette for every frame (from the first, which shows every colour of the scene):
    # frames then differ only where the picture moved, and the GIF stores only that.
    palette = Image.fromarray(first_rgb).quantize(
        colors=128, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE
    )

    def paletted():
        for k, rgb in enumerate(images, 1):
            progress(k)
            yield Image.fromarray(rgb).quantize(palette=palette, dither=Image.Dither.NONE)

    it = paletted()
    first = Image.fromarray(first_rgb).quantize(palette=palette, dither=Image.Dither.NONE)
    with atomic_write(path, binary=True) as fh:
        first.save(fh, format="GIF", save_all=True, append_images=it, loop=0,
                   duration=max(20, round(1000.0 / fps)), optimize=False)  # fmt: skip


def _mp4(images, path: Path, fps: float, progress) -> None:
    import subprocess

    with atomic_write(path, binary=True) as fh:
        proc: subprocess.Popen[bytes] | None = None
        try:
            for k, rgb in enumerate(images):
                progress(k)
                if proc is None:
                    h, w = rgb.shape[:2]
                    proc = subprocess.Popen(
                        ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt",
                         "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-vf",
                         "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-f", "mp4",
                         "-movflags", "frag_keyframe+empty_moov", "pipe:1"],
                        stdin=subprocess.PIPE, stdout=fh, stderr=subprocess.PIPE,
                    )  # fmt: skip
                # stdin and stderr are pipes (PIPE), never None
                cast(IO[bytes], proc.stdin).write(np.ascontiguousarray(rgb).tobytes())
            if proc is None:  # frame_times gives at least one frame
                raise Heli3dofError("no frames to encode")
            cast(IO[bytes], proc.stdin).close()
            if proc.wait() != 0:
                error = cast(IO[bytes], proc.stderr).read()
                raise Heli3dofError(f"ffmpeg failed: {error.decode()[-300:]}")
        finally:
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()


_PLAYER = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{title}</title></head>
<body style="font-family:sans-serif">
<img id="frame" alt="{title}" style="max-width:100%">
<div><button id="play">pause</button>
<input id="seek" type="range" min="0" max="{last}" value="0" style="width:60%">
<span id="count"></span></div>
<script>
const frames = [{frames}];
const img = document.getElementById("frame"), seek = document.getElementById("seek");
const count = document.getElementById("count"), play = document.getElementById("play");
let k = 0, timer = null;
function show(i) {{ k = i; img.src = "data:image/jpeg;base64," + frames[i]; seek.value = i;
  count.textContent = (i + 1) + " / " + frames.length; }}
function tick() {{ show((k + 1) % frames.length); }}
function start() {{ timer = setInterval(tick, {interval}); play.textContent = "pause"; }}
function stop() {{ clearInterval(timer); timer = null; play.textContent = "play"; }}
play.onclick = () => (timer ? stop() : start());
seek.oninput = () => {{ stop(); show(Number(seek.value)); }};
show(0); start();
</script></body></html>
"""


def _html(images, path: Path, fps: float, progress, title: str) -> None:
    """A self-contained page: every frame embedded (JPEG), a play/pause button and a slider.
    Unlike matplotlib's ``to_jshtml`` it never drops frames past an embedding limit; the
    frame count is capped by MAX_FRAMES instead."""
    import base64
    import html
    import io

    from PIL import Image

    encoded = []
    for k, rgb in enumerate(images):
        progress(k)
        buf = io.BytesIO()
        Image.fromarray(rgb).save(buf, format="JPEG", quality=85)
        encoded.append('"' + base64.b64encode(buf.getvalue()).decode("ascii") + '"')
    page = _PLAYER.format(title=html.escape(title), last=len(encoded) - 1,
                          frames=",\n".join(encoded), interval=round(1000.0 / fps))  # fmt: skip
    with atomic_write(path) as fh:
        fh.write(page)


def animate(source, out=None, *, fps: float | None = None, speed: float = 1.0,
            dpi: int | None = None, quality: str = "normal", force_scale: float | None = None,
            progress=None):  # fmt: skip
    """Animate a run (a ``SimResult``, a ``Track`` or a run CSV's path) into ``out``
    (``.gif``: Pillow; ``.mp4``: ffmpeg; ``.html``: a self-contained page), ``fps`` frames
    per second of video showing ``speed`` seconds of run per second, at ``dpi`` (the
    figure is 10 × 5 inches). ``quality`` sets the size against the smoothness: "draft"
    (8 fps, 60 dpi), "normal" (10 fps, 80 dpi), "high" (25 fps, 110 dpi); ``fps`` and ``dpi``
    override its parts. ``progress``: a stream (stderr) for a progress line. Returns the
    path written, or the ``FuncAnimation`` when ``out`` is None (e.g. for a notebook).

    Frames are drawn by blitting (``frames``): the 20 s run of the README's tour at the
    default settings takes ≈ 10–15 s on 2 cores (``benchmarks/bench_animation.py``)."""
    from .validate import choice

    choice(quality, "animation quality", list(QUALITY))
    fps = QUALITY[quality][0] if fps is None else fps
    dpi = QUALITY[quality][1] if dpi is None else dpi
    if out is not None:  # refuse a file we cannot write before reading or drawing anything
        out = Path(out)
        if out.is_dir():
            raise ConfigError(f"--out {str(out)!r} is a folder; give a file name ending in "
                              f"one of {FORMATS}")  # fmt: skip
        if out.suffix.lower() not in FORMATS:
            raise ConfigError(f"animation file {str(out)!r}: the suffix must be one of {FORMATS}")
        if out.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
            raise Heli3dofError("writing .mp4 needs ffmpeg on PATH; write a .gif or .html")
    if isinstance(source, Track):
        track = source
    elif isinstance(source, str | os.PathLike):
        track = Track.from_csv(source)
    else:
        track = Track.from_result(source)
    if track.t.size < 2:
        raise ConfigError("a run of fewer than two samples cannot be animated")
    if out is None:
        return build(track, fps=fps, speed=speed, dpi=dpi, force_scale=force_scale)[1]
    n = check_options(float(track.t[-1] - track.t[0]), fps, speed, dpi)
    bar = _Progress(progress, n, f"animating {out.name}:")
    images = frames(track, fps=fps, speed=speed, dpi=dpi, force_scale=force_scale)
    kind = out.suffix.lower()
    bar(0)
    try:
        if kind == ".gif":
            _gif(images, out, fps, bar)
        elif kind == ".mp4":
            _mp4(images, out, fps, bar)
        else:
            _html(images, out, fps, bar, track.title)
        bar(n)
    finally:
        bar.close()
    return out
