"""``airjet animate``: a run drawn period by period, as GIF (Pillow) or MP4 (ffmpeg).

Each frame shows the surface or the strip at one recorded instant t_k:

- every nozzle: a grey square when closed; a red triangle pointing along the jet when it
  blows (the command applied over the period that starts at t_k; the last frame, at the
  end of the run, shows the command of the period that just ended);
- every detector: a small open circle, filled yellow when it reads "covered" at t_k (when
  the run recorded the detectors: ``airjet simulate`` does, in ``trajectory.csv``'s
  ``sensors`` column);
- the part: its polygon (``N`` faces, circumradius ``R``: the FMU's parameters in force)
  turned by theta, its centre marked;
- the target: the band y_g +/- band (stabilization) or the window of the north border
  (conveying); the time and the controller's name.

The layout (nozzles, axes, detectors) is read from the task's FMU, as everywhere else.
Time runs as in the plant by default: a frame every ``every`` periods lasts
``every * T / speed`` seconds of video, so at ``speed`` 1 one second of plant is one second
of video; the last frame (the run's end) shows for one frame's time.  A GIF keeps frame
durations in hundredths of a second: the rounding is carried from frame to frame, and no
frame is shorter than 0.02 s (viewers slow shorter ones down), so GIF frames of under
0.02 s are refused (``--every`` higher, ``--speed`` lower, or an MP4), and so are GIFs of
more than 2000 frames (Pillow holds every frame until the file is written; an MP4 is
streamed to ffmpeg, at a constant frame rate).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from airjet_ctrl import Layout
from airjet_ctrl.errors import FileFormatError, InputError
from airjet_ctrl.readers import read_text, refusal
from co_sim.core.drawing import COLOURS, RunDrawing

__all__ = ["RecordedRun", "RunDrawing", "AnimationError", "load_runs", "run_from_episode", "default_every",
           "frame_instants", "plan_animation", "write_animation", "write_still", "animate", "ffmpeg_available",
           "COLOURS"]

#: the shortest frame a GIF viewer shows at its duration: 0.02 s (browsers show shorter ones at 0.1 s)
GIF_MIN_FRAME_S = 0.02
#: the most frames of a GIF: Pillow holds them all until the file is written (an MP4 is streamed to ffmpeg)
GIF_MAX_FRAMES = 2000


class AnimationError(FileFormatError):
    """A run folder cannot be animated: a file missing or not as ``airjet simulate`` writes it."""


@dataclass
class RecordedRun:
    """One run as the animation needs it.

    Attributes
    ----------
    task : co_sim.core.tasks.Task
    controller : str
        The controller's name, as shown.
    label : str
        The run's label (``trajectory.csv``'s ``run`` column).
    t : ndarray, shape (n + 1,)
        Instants, s.
    state : ndarray, shape (n + 1, 6)
        x, y (mm), theta (rad), vx, vy (mm/s), omega (rad/s).
    valves : ndarray of int8, shape (n, M)
        The command applied over each period.
    sensors : ndarray of bool, shape (n + 1, D), or None
        The detectors' readings at each instant, when recorded.
    layout : Layout
        The FMU's layout.
    sides : int
        Faces of the part's polygon (the FMU's ``N``).
    radius_mm : float
        Its circumradius (the FMU's ``R``), mm.
    period : float
        The sample period T, s.
    """

    task: object
    controller: str
    label: str
    t: np.ndarray
    state: np.ndarray
    valves: np.ndarray
    sensors: np.ndarray | None
    layout: Layout
    sides: int
    radius_mm: float
    period: float


def plant_geometry(task, parameters: dict | None) -> tuple[Layout, int, float, float]:
    """The layout, the part's faces and circumradius (mm) and the period (s) of the task's FMU."""
    from co_sim.core.plant import Plant

    with Plant(task.fmu, {**task.fixed, **(parameters or {})}) as plant:
        return plant.layout, int(plant.parameter("N")), float(plant.parameter("R")) * 1e3, plant.period


def run_from_episode(ep, task, controller: str, label: str = "", parameters: dict | None = None,
                     geometry: tuple | None = None) -> RecordedRun:
    """A :class:`RecordedRun` of an in-memory :class:`~co_sim.core.master.Episode` (``geometry``: from
    :func:`plant_geometry`, to read the FMU once for several runs)."""
    layout, sides, radius, period = geometry or plant_geometry(task, parameters)
    return RecordedRun(task, controller, label, np.asarray(ep.t), np.asarray(ep.state), np.asarray(ep.valves, np.int8),
                       None if getattr(ep, "sensors", None) is None else np.asarray(ep.sensors, bool), layout, sides,
                       radius, period)


_SYMBOL = {"-": -1, "0": 0, "+": 1}
#: the largest trajectory.csv a run folder may hold, bytes: a row of the surface, its sensors included, is 290 bytes,
#: so a run of 600 s (the longest --duration) is 17 MB, and this holds 15 of them (simulate --vx0 runs several)
MAX_TRAJECTORY_BYTES = 256 * 2**20


def why_refused(run_dir: Path) -> str | None:
    """Why :func:`load_runs` refuses the run folder ``run_dir`` (its error's message), or None if it accepts it."""
    return refusal(load_runs, run_dir)


def _read_summary(where: Path):
    """The task, the controller's name and the FMU parameters of a run, from its summary.json, checked."""
    from co_sim.core.tasks import TASKS

    text = read_text(where, AnimationError, "the summary.json of airjet simulate")
    try:
        summary = json.loads(text)
        task_name, controller = summary["task"], summary["controller"]
        reading = summary.get("reading") or {}
        parameters = (reading.get("fmu_parameters") or {}) if isinstance(reading, dict) else None
    except (ValueError, KeyError, TypeError, RecursionError) as exc:
        raise AnimationError(f"{where}: not a summary of airjet simulate ({exc.__class__.__name__}: "
                             f"{str(exc)[:100]})") from None
    if not isinstance(task_name, str) or task_name not in TASKS:
        raise AnimationError(f"{where}: unknown task {str(task_name)[:40]!r}; expected one of {', '.join(TASKS)}")
    if not isinstance(controller, str):
        raise AnimationError(f"{where}: controller {str(controller)[:40]!r}: expected its name")
    if not isinstance(parameters, dict) or not all(isinstance(k, str) for k in parameters):
        raise AnimationError(f"{where}: reading.fmu_parameters: expected a table of the FMU's parameters")
    return TASKS[task_name], controller, parameters


def load_runs(run_dir: Path) -> list[RecordedRun]:
    """Every run of a folder written by ``airjet simulate`` (``trajectory.csv`` and ``summary.json``)."""
    run_dir = Path(run_dir)
    expected = "a folder written by airjet simulate (trajectory.csv and summary.json)"
    if not run_dir.is_dir():
        raise AnimationError(f"{run_dir}: not a folder; expected {expected}")
    for name in ("trajectory.csv", "summary.json"):
        if not (run_dir / name).is_file():
            raise AnimationError(f"{run_dir}: no {name}; expected {expected}")
    task, controller, parameters = _read_summary(run_dir / "summary.json")
    layout, sides, radius, period = plant_geometry(task, parameters)
    path = run_dir / "trajectory.csv"
    if path.stat().st_size > MAX_TRAJECTORY_BYTES:
        raise AnimationError(f"{path}: {path.stat().st_size} bytes; a trajectory of airjet simulate (at most 600 s) "
                             f"holds at most {MAX_TRAJECTORY_BYTES}")
    rows: dict[str, list] = {}
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            need = ["run", "t_s", "x_mm", "y_mm", "theta_rad", "vx_mm_s", "vy_mm_s", "omega_rad_s", "valves"]
            missing = [c for c in need if c not in (reader.fieldnames or [])]
            if missing:
                raise AnimationError(f"{path}: column(s) {', '.join(missing)} missing; expected the columns of "
                                     f"airjet simulate: {', '.join(need)} (and sensors)")
            for line, r in enumerate(reader, 2):
                if None in r or None in r.values():  # a row longer or shorter than the header
                    raise AnimationError(f"{path}, line {line}: not the {len(reader.fieldnames)} fields of the "
                                         "header")
                rows.setdefault(r["run"], []).append((line, r))
    except UnicodeDecodeError:
        raise AnimationError(f"{path}: not a text file (expected the CSV of airjet simulate)") from None
    except csv.Error as exc:  # a field over the csv module's limit (131,072 characters), a NUL byte
        raise AnimationError(f"{path}: not the CSV of airjet simulate ({exc})") from None
    if not rows:
        raise AnimationError(f"{path}: no rows")
    runs = []
    for label, lines in rows.items():
        t, state, valves, sensors = [], [], [], []
        for line, r in lines:
            where = f"{path}, line {line}"
            try:
                t.append(float(r["t_s"]))
                state.append([float(r[c]) for c in need[2:8]])
            except (TypeError, ValueError):
                raise AnimationError(f"{where}: expected numbers in t_s .. omega_rad_s") from None
            v = r["valves"] or ""
            if v:
                if len(v) != layout.n_nozzles or set(v) - set(_SYMBOL):
                    raise AnimationError(f"{where}: valves {v[:20]!r}...: expected {layout.n_nozzles} characters "
                                         f"among +, 0, - (one per nozzle of the {layout.name} FMU)")
                valves.append([_SYMBOL[c] for c in v])
            s = r.get("sensors")
            if s:
                if len(s) != layout.n_detectors or set(s) - {"0", "1"}:
                    raise AnimationError(f"{where}: sensors {s[:20]!r}...: expected {layout.n_detectors} characters "
                                         f"0 or 1 (one per detector of the {layout.name} FMU)")
                sensors.append([c == "1" for c in s])
        n = len(t) - 1
        if len(valves) != n:
            raise AnimationError(f"{path}: run {label!r}: {len(valves)} rows with valves for {n} periods (every row "
                                 "but a run's last holds the command of its period)")
        if sensors and len(sensors) != n + 1:
            raise AnimationError(f"{path}: run {label!r}: sensors on {len(sensors)} of {n + 1} rows")
        if not all(math.isfinite(x) for row in state for x in row):
            raise AnimationError(f"{path}: run {label!r}: a state that is not finite")
        _check_reach(path, label, np.array(state), layout, task, period)
        if not all(math.isfinite(x) for x in t) or any(b <= a for a, b in zip(t, t[1:])):
            raise AnimationError(f"{path}: run {label!r}: t_s must be finite and increase from row to row")
        runs.append(RecordedRun(task, controller, label, np.array(t), np.array(state),
                                np.array(valves, np.int8).reshape(n, layout.n_nozzles),
                                np.array(sensors, bool) if sensors else None, layout, sides, radius, period))
    return runs


def _check_reach(path: Path, label: str, state: np.ndarray, layout: Layout, task, period: float) -> None:
    """Refuse positions and speeds no run of the task can reach: a speed above the FMU's declared bound of start
    speeds (10 m/s: about twice the main jet's, more than the air can give the part), a centre farther from the layout's
    area than one period at that speed plus the part itself (an episode ends when the centre leaves the area)."""
    from co_sim.core.plant import parameter_range

    top = max(abs(b) for b in parameter_range(task.fmu, "vx0")) * 1e3  # mm/s
    fastest = float(np.abs(state[:, 3:5]).max(initial=0.0))
    if fastest > top:
        raise AnimationError(f"{path}: run {label!r}: a speed of {fastest:.6g} mm/s; a part of this model moves at "
                             f"most {top:g} mm/s (about twice the main jet's: more than the air can give it)")
    x0, x1, y0, y1 = layout.area
    margin = top * period + 10.0  # a period at the top speed, and the part's size
    out = (state[:, 0] < x0 - margin) | (state[:, 0] > x1 + margin) | (state[:, 1] < y0 - margin) | \
        (state[:, 1] > y1 + margin)
    if out.any():
        x, y = state[np.argmax(out), :2]
        raise AnimationError(f"{path}: run {label!r}: a centre at ({x:.6g}, {y:.6g}) mm, farther than {margin:g} mm "
                             f"from the {layout.name} layout's area {layout.area} (an episode ends when the centre "
                             "leaves it)")


def default_every(period: float, speed: float) -> int:
    """Periods per frame: the fewest whose frame lasts at least 0.04 s of video (25 frames/s at speed 1)."""
    return max(1, math.ceil(0.04 * speed / period - 1e-9))


def frame_instants(n_instants: int, every: int) -> np.ndarray:
    """The instants drawn: 0, every, 2 every, ... and always the last one."""
    k = np.arange(0, n_instants, every)
    return k if k[-1] == n_instants - 1 else np.r_[k, n_instants - 1]


def ffmpeg_available() -> str | None:
    """The path of ``ffmpeg`` (Debian's ``ffmpeg`` package), or None."""
    return shutil.which("ffmpeg")


def _gif_durations_ms(frame_s: list[float]) -> list[int]:
    """Frame durations in ms, multiples of 10 (GIF's unit), the rounding carried so the sum stays exact,
    and none under :data:`GIF_MIN_FRAME_S` (what a short last span or the rounding would give is taken
    from the last frame, whose time is one frame's anyway)."""
    ends = np.rint(np.cumsum(frame_s) * 100).astype(int)
    cs = [int(v) for v in np.diff(np.r_[0, ends])]
    least = int(round(GIF_MIN_FRAME_S * 100))
    for i in range(len(cs) - 1):
        if cs[i] < least:
            cs[-1] -= least - cs[i]
            cs[i] = least
    cs[-1] = max(cs[-1], least)
    return [c * 10 for c in cs]


def plan_animation(run: RecordedRun, path: Path, speed: float = 1.0, every: int | None = None) -> tuple:
    """Check an animation before anything is drawn: (kind, every, drawn instants, ffmpeg or None), or an
    InputError naming the option and what would do."""
    path = Path(path)
    kind = path.suffix.lower()
    if kind not in (".gif", ".mp4"):
        raise InputError(f"--out {path}: expected a file name ending in .gif or .mp4")
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and 0.01 <= speed <= 100):
        raise InputError(f"--speed {speed}: expected a factor of real time in [0.01, 100]")
    every = default_every(run.period, speed) if every is None else every
    if not (isinstance(every, int) and 1 <= every <= 10_000):
        raise InputError(f"--every {every}: expected a whole number of periods per frame in [1, 10000]")
    ffmpeg = ffmpeg_available() if kind == ".mp4" else None
    if kind == ".mp4" and ffmpeg is None:
        raise InputError(f"--out {path}: MP4 needs ffmpeg on the PATH (Debian: apt-get install ffmpeg); "
                         "write a .gif instead (Pillow, no system dependency)")
    instants = frame_instants(len(run.t), every)
    if kind == ".gif":
        frame = every * run.period / speed
        if frame < GIF_MIN_FRAME_S - 1e-12:
            least = math.ceil(GIF_MIN_FRAME_S * speed / run.period - 1e-9)
            raise InputError(f"--every {every} at --speed {speed:g}: frames of {frame:g} s; GIF viewers show frames "
                             f"under {GIF_MIN_FRAME_S:g} s at 0.1 s, so the GIF would not play at this speed: give "
                             f"--every {least} or more, --speed {every * run.period / GIF_MIN_FRAME_S:g} or less, "
                             "or an .mp4")
        if len(instants) > GIF_MAX_FRAMES:
            least = math.ceil(every * len(instants) / GIF_MAX_FRAMES)
            raise InputError(f"--out {path}: {len(instants)} frames; a GIF is held whole in memory until it is "
                             f"written, so at most {GIF_MAX_FRAMES}: give --every {least} or more, or an .mp4 "
                             "(streamed to ffmpeg)")
    return kind, every, instants, ffmpeg


def write_animation(run: RecordedRun, path: Path, *, speed: float = 1.0, every: int | None = None,
                    progress: bool = False) -> dict:
    """Draw ``run`` and write it to ``path`` (``.gif`` or ``.mp4``); returns what was written.

    The file appears whole or not at all (a temporary name, then a rename).
    """
    path = Path(path)
    kind, every, instants, ffmpeg = plan_animation(run, path, speed, every)
    # each frame lasts until the next drawn instant (the last one: one frame's time)
    spans = np.diff(np.r_[run.t[instants], run.t[instants[-1]] + every * run.period])
    frame_s = list(spans / speed)
    drawing = RunDrawing(run)
    from co_sim.runs.lifecycle import unique_temp
    from co_sim.runs.progress import progress_bar

    tmp = unique_temp(path)
    try:
        with progress_bar(len(instants), f"animate {path.name}", "frame", enabled=progress) as bar:
            def frames():
                for k in instants:
                    yield drawing.frame(int(k))
                    bar.update(1)

            if kind == ".gif":
                durations = _gif_durations_ms(frame_s)
                _write_gif(drawing, frames(), durations, tmp)
                written_s = sum(durations) / 1000
            else:
                fps = Fraction(speed).limit_denominator(1000) / (every * Fraction(run.period).limit_denominator(10**6))
                _write_mp4(drawing, frames(), fps, tmp, ffmpeg)
                written_s = float(len(instants) / fps)  # a constant frame rate: the last, shorter span too
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
        drawing.close()
    return {"file": str(path), "frames": len(instants), "every": every, "speed": speed,
            "duration_s": round(written_s, 6), "size_px": list(drawing.size)}


def _write_gif(drawing: RunDrawing, frames, durations_ms: list[int], path: Path) -> None:
    from PIL import Image

    # one palette for every frame: from a frame with every jet open and every detector lit
    run = drawing.run
    probe = drawing.frame(0, commands=np.where(np.arange(run.layout.n_nozzles) % 2 == 0, 1, -1).astype(np.int8))
    if run.sensors is not None:
        probe = np.concatenate([probe, drawing.frame(0, commands=np.zeros(run.layout.n_nozzles, np.int8),
                                                     lit=np.ones(run.layout.n_detectors, bool))])
    palette = Image.fromarray(probe).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    images = (Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames)
    first = next(images)
    first.save(path, format="GIF", save_all=True, append_images=images, duration=durations_ms,
               loop=0, disposal=1, optimize=False)


def _write_mp4(drawing: RunDrawing, frames, fps: Fraction, path: Path, ffmpeg: str) -> None:
    w, h = drawing.size
    cmd = [ffmpeg, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
           "-framerate", f"{fps.numerator}/{fps.denominator}", "-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p",
           "-f", "mp4", str(path)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        for f in frames:
            proc.stdin.write(f.tobytes())
        proc.stdin.close()
        err = proc.stderr.read().decode(errors="replace")
        if proc.wait() != 0:
            raise AnimationError(f"ffmpeg failed writing {path}: {err.strip()[-300:]}")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _still_instant(run: RecordedRun, t: float) -> int:
    """The recorded instant nearest ``t`` (s), or an InputError when ``t`` is not a time of the run."""
    if not (math.isfinite(t) and run.t[0] - 1e-9 <= t <= run.t[-1] + 1e-9):
        raise InputError(f"--still {t:g}: expected a time of the run, in [{run.t[0]:g}, {run.t[-1]:g}] s")
    return int(np.argmin(np.abs(run.t - t)))


def write_still(run: RecordedRun, path: Path, t: float) -> dict:
    """The frame of the instant nearest ``t`` (s) as a PNG: the animation's own frame, for documents."""
    from PIL import Image

    from co_sim.runs.lifecycle import unique_temp

    k = _still_instant(run, t)
    drawing = RunDrawing(run)
    tmp = unique_temp(path)
    try:
        Image.fromarray(drawing.frame(k)).save(tmp, format="PNG")
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
        drawing.close()
    return {"file": str(path), "frames": 1, "instant_s": float(run.t[k]), "size_px": list(drawing.size)}


def animate(run_dir: Path, out: Path | None = None, *, speed: float = 1.0, every: int | None = None,
            run: str | None = None, force: bool = False, progress: bool = False,
            still: float | None = None) -> list[dict]:
    """``airjet animate``: one animation per run of ``run_dir`` (or of the run ``run``: its label or
    its number, 1 first); ``out``: the file, when one run is drawn (default
    ``run_dir/animation.gif``, ``animation_<k>.gif`` for run k of several).  ``still``: instead,
    the frame at that time (s) as a PNG (default ``run_dir/still.png``, ``still_<k>.png``)."""
    runs = load_runs(run_dir)
    if run is not None:
        labels = [r.label for r in runs]
        if run in labels:
            chosen = [labels.index(run)]
        elif run.isdigit() and 1 <= int(run) <= len(runs):
            chosen = [int(run) - 1]
        else:
            raise InputError(f"--run {run!r}: expected a run's number (1 to {len(runs)}) or its label: "
                             + "; ".join(labels))
    else:
        chosen = list(range(len(runs)))
    if out is not None and len(chosen) > 1:
        raise InputError(f"--out {out}: {run_dir}/trajectory.csv holds {len(runs)} runs; choose one with --run "
                         f"(1 to {len(runs)}) or leave --out out (one file per run in {run_dir})")
    stem, suffixes = ("animation", (".gif", ".mp4")) if still is None else ("still", (".png",))
    if out is None:
        targets = [Path(run_dir) / (f"{stem}{suffixes[0]}" if len(runs) == 1 else f"{stem}_{i + 1}{suffixes[0]}")
                   for i in chosen]
    else:
        targets = [Path(out)]
    for t in targets:
        if t.suffix.lower() not in suffixes:
            raise InputError(f"--out {t}: expected a file name ending in {' or '.join(suffixes)}"
                             + (" (--still writes one frame)" if still is not None else ""))
        if t.exists() and not force:
            raise InputError(f"--out {t}: exists; choose another name or pass --force")
        if not t.parent.is_dir():
            raise InputError(f"--out {t}: the folder {t.parent} does not exist")
    for i, t in zip(chosen, targets):  # every file checked before the first is drawn
        _still_instant(runs[i], still) if still is not None else plan_animation(runs[i], t, speed, every)
    from co_sim.runs.lifecycle import Interrupted, graceful_stop, list_in_marker

    done = []
    try:
        with graceful_stop():  # SIGINT / SIGTERM: the file being drawn is not written, the finished ones stay
            for i, t in zip(chosen, targets):
                done.append(write_still(runs[i], t, still) if still is not None else
                            write_animation(runs[i], t, speed=speed, every=every, progress=progress))
    except Interrupted as exc:
        kept = ", ".join(Path(d["file"]).name for d in done) or "none"
        exc.detail = f"{targets[len(done)].name} not written (nothing of it is left); finished: {kept}"
        raise
    finally:
        written = {Path(d["file"]).name for d in done}
        list_in_marker(run_dir, [t.name for t in targets if t.name in written
                                 and t.parent.resolve() == Path(run_dir).resolve()])

    # (files drawn into the run's folder belong to its run: the next `simulate --force` there replaces them too)
    return done
