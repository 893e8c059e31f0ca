"""``airjet animate``: frames per period, the part where the trajectory says, jets drawn apart from closed nozzles."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from co_sim.core.tasks import get_task
from co_sim.studies.animate import (
    COLOURS,
    AnimationError,
    RunDrawing,
    animate,
    ffmpeg_available,
    frame_instants,
    load_runs,
    run_from_episode,
    write_animation,
)
from co_sim.studies.experiments import simulate


@pytest.fixture(scope="module")
def conveying_run(tmp_path_factory):
    """A short conveying run of the static field, with its detectors recorded (airjet simulate)."""
    out = tmp_path_factory.mktemp("conveying")
    simulate(get_task("conveying"), "pvf", out, seed=2, vx0=[-30.0], duration=0.3)
    return out


@pytest.fixture(scope="module")
def stabilization_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("stabilization")
    simulate(get_task("stabilization"), "pvf", out, seed=2, y0=5.0, duration=0.5)
    return out


def _frames(path) -> list[np.ndarray]:
    im = Image.open(path)
    frames = []
    for k in range(im.n_frames):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB")).astype(int))
    return frames


def _part_centre(frame: np.ndarray) -> tuple[float, float]:
    """Centre (column, row) of the pixels of the part's colour."""
    mask = (np.abs(frame - np.array(COLOURS["part"])).sum(axis=2) < 30)
    rows, cols = np.nonzero(mask)
    assert len(rows) > 200, "the part is not drawn"
    return float(cols.mean()), float(rows.mean())


def test_one_frame_per_period_and_the_part_at_the_recorded_first_and_last_positions(conveying_run, tmp_path):
    run, = load_runs(conveying_run)
    n = len(run.t)
    assert run.sensors is not None and run.sensors.shape == (n, run.layout.n_detectors)
    info = write_animation(run, tmp_path / "a.gif", every=1, speed=0.5)  # 0.02 s frames: GIF's shortest
    frames = _frames(tmp_path / "a.gif")
    assert len(frames) == info["frames"] == n  # one frame per recorded instant
    drawing = RunDrawing(run)
    assert frames[0].shape == (drawing.size[1], drawing.size[0], 3)
    for k, frame in ((0, frames[0]), (n - 1, frames[-1])):
        want = drawing.to_pixel(*run.state[k, :2])
        got = _part_centre(frame)
        assert math.dist(want, got) < 2.0, (k, want, got)
    # the part moved by more than the tolerance: the check above could fail
    assert math.dist(drawing.to_pixel(*run.state[0, :2]), drawing.to_pixel(*run.state[-1, :2])) > 20


def test_every_n_periods(conveying_run, tmp_path):
    run, = load_runs(conveying_run)
    write_animation(run, tmp_path / "b.gif", every=4)
    # a GIF holds every frame in memory until written: more than GIF_MAX_FRAMES are refused
    from co_sim.studies import animate as module

    long = module.RecordedRun(run.task, run.controller, "", np.arange(3001) * 0.01, np.repeat(run.state[:1], 3001, 0),
                              np.zeros((3000, run.layout.n_nozzles), np.int8), None, run.layout, run.sides,
                              run.radius_mm, run.period)
    with pytest.raises(Exception, match=r"3001 frames; a GIF is held whole in memory until it is written, so at "
                                        r"most 2000: give --every 2 or more, or an .mp4"):
        write_animation(long, tmp_path / "long.gif", every=1, speed=0.5)
    frames = _frames(tmp_path / "b.gif")
    ks = frame_instants(len(run.t), 4)
    assert len(frames) == len(ks) == math.ceil((len(run.t) - 1) / 4) + 1
    assert list(ks[:3]) == [0, 4, 8] and ks[-1] == len(run.t) - 1


def test_frame_durations_are_real_time(conveying_run, tmp_path):
    run, = load_runs(conveying_run)
    for speed, every in ((1.0, 4), (0.5, 3), (2.0, 4), (0.3, 1)):
        write_animation(run, tmp_path / "c.gif", every=every, speed=speed)
        im = Image.open(tmp_path / "c.gif")
        durations = []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
        total = sum(durations) / 1000
        plant = run.t[-1] - run.t[0] + every * run.period  # the run's time, and the last frame's
        assert all(d % 10 == 0 and d >= 20 for d in durations), durations  # none a viewer would slow down
        assert abs(total - plant / speed) <= 0.0101, (speed, every, total, plant / speed)
    # a GIF of frames under 0.02 s is refused, naming what would do
    with pytest.raises(Exception, match=r"--every 1 at --speed 1: frames of 0.01 s; .*give --every 2 or more, "
                                        r"--speed 0.5 or less, or an .mp4"):
        write_animation(run, tmp_path / "d.gif", every=1)
    assert not (tmp_path / "d.gif").exists()


def test_jets_are_drawn_apart_from_closed_nozzles(stabilization_run, tmp_path):
    run, = load_runs(stabilization_run)
    run.sensors = None  # the detectors sit on the nozzles' centres: draw the nozzles alone
    drawing = RunDrawing(run)
    lay = run.layout
    for k in range(len(run.valves)):
        far = np.hypot(*(lay.nozzle_xy - run.state[k, :2]).T) > run.radius_mm + 1.5
        blowing = np.flatnonzero(far & (run.valves[k] == 1))
        closed = np.flatnonzero(far & (run.valves[k] == 0))
        if len(blowing) and len(closed):
            break
    else:
        pytest.fail("no period with a +1 and a closed nozzle away from the part")
    frame = drawing.frame(k).astype(int)

    def colour(i):
        col, row = drawing.to_pixel(*lay.nozzle_xy[i])
        return frame[int(round(row)), int(round(col))]

    jet, grey = np.array(COLOURS["jet"]), np.array(COLOURS["closed"])
    for i in blowing:
        assert np.abs(colour(i) - jet).sum() < 40, (i, colour(i))
    for i in closed:
        assert np.abs(colour(i) - grey).sum() < 40, (i, colour(i))


def test_covered_detectors_are_lit(conveying_run):
    run, = load_runs(conveying_run)
    k = int(np.flatnonzero(run.sensors.any(axis=1))[-1])
    drawing = RunDrawing(run)
    frame = drawing.frame(k).astype(int)
    lit = np.array(COLOURS["lit"])
    for j in range(run.layout.n_detectors):
        col, row = drawing.to_pixel(*run.layout.detector_xy[j])
        is_lit = np.abs(frame[int(round(row)), int(round(col))] - lit).sum() < 40
        assert is_lit == bool(run.sensors[k, j]), j


def test_simulate_animate_and_the_cli(tmp_path, capsys):
    from co_sim.cli import main

    # refused before anything runs: a run too long for a GIF, a speed given twice (labels and files would collide)
    for args, message in ((["--task", "stabilization", "--duration", "100"],
                           "--animate: up to 2501 frames (one every 4 periods), over a GIF's 2000"),
                          (["--task", "conveying", "--vx0", "-30", "-30"], "--vx0 -30 -30: each speed once")):
        assert main(["simulate", "--controller", "pvf", *args, "--animate", "--out", str(tmp_path / "no")]) == 2
        assert message in capsys.readouterr().err and not (tmp_path / "no").exists()

    out = tmp_path / "run"
    assert main(["simulate", "--task", "stabilization", "--controller", "pvf", "--y0", "6", "--duration", "0.4",
                 "--animate", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["animations"] == ["animation.gif"] and (out / "animation.gif").stat().st_size > 1000
    assert len(_frames(out / "animation.gif")) == math.ceil(40 / 4) + 1
    # airjet animate: refuses to overwrite, then draws with --force, --every, --speed
    assert main(["animate", str(out)]) == 2
    assert "animation.gif: exists" in capsys.readouterr().err
    assert main(["animate", str(out), "--out", str(tmp_path / "x.gif"), "--every", "2", "--speed", "0.5"]) == 0
    assert "21 frames" in capsys.readouterr().out
    assert len(_frames(tmp_path / "x.gif")) == 21


@pytest.mark.parametrize("case, args, message", [
    ("`airjet animate RUN --out x.avi`", ["--out", "x.avi"], "expected a file name ending in .gif or .mp4"),
    ("`airjet animate RUN --run 3` of a one-run folder", ["--run", "3"], "--run '3': expected a run's number (1 to 1)"),
    ("`airjet animate RUN --speed 0`", ["--speed", "0"], "expected a factor of real time in [0.01, 100]"),
    ("`airjet animate RUN --every 0`", ["--every", "0"], "expected a whole number in [1, 10000]"),
    ("`airjet animate RUN --every 1` (GIF frames of 0.01 s)", ["--every", "1"],
     "frames of 0.01 s; GIF viewers show frames under 0.02 s at 0.1 s"),
    ("`airjet animate RUN --still 0.2 --every 3`", ["--still", "0.2", "--every", "3"],
     "--every and --speed: not with --still (one frame)"),
])
def test_cli_bad_values(stabilization_run, tmp_path, capsys, case, args, message):
    from co_sim.cli import main

    args = [a.replace("x.avi", str(tmp_path / "x.avi")) for a in args]
    try:
        code = main(["animate", str(stabilization_run), *args])
    except SystemExit as exc:  # argparse's refusals
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.avi").exists() and not (stabilization_run / "animation.gif").exists()


def _bad_folder(tmp_path, conveying_run, what: str):
    bad = tmp_path / "bad"
    if what == "missing":
        return tmp_path / "nowhere"
    bad.mkdir()
    if what == "empty":
        return bad
    (bad / "summary.json").write_text((conveying_run / "summary.json").read_text())
    text = (conveying_run / "trajectory.csv").read_text().splitlines()
    if what == "short valves":
        text[1] = text[1].replace(",+", ",", 1)  # one nozzle's command missing on the first row
    elif what == "short sensors":
        text[2] = text[2][:-1]
    elif what == "columns":
        text = ["run,t_s", "x,0"]
    elif what == "summary":
        (bad / "summary.json").write_text("[]")
    (bad / "trajectory.csv").write_text("\n".join(text) + "\n")
    return bad


@pytest.mark.parametrize("case, what, message", [
    ("a folder that does not exist", "missing", "not a folder; expected a folder written by airjet simulate"),
    ("a folder without trajectory.csv", "empty", "no trajectory.csv"),
    ("a row with 95 valve commands on the 96-nozzle surface", "short valves",
     r"line 2: valves .*expected 96 characters among \+, 0, -"),
    ("a row with 99 detector readings of 100", "short sensors", r"line 3: sensors .*expected 100 characters 0 or 1"),
    ("a trajectory.csv without the state columns", "columns", r"column\(s\) x_mm, y_mm"),
    ("a summary.json that is not airjet simulate's", "summary", "not a summary of airjet simulate"),
])
def test_bad_run_folders(tmp_path, conveying_run, case, what, message):
    folder = _bad_folder(tmp_path, conveying_run, what)
    with pytest.raises(AnimationError, match=message):
        load_runs(folder)
    with pytest.raises(AnimationError, match=message):
        animate(folder)
    assert not (folder / "animation.gif").exists()


def test_mp4(conveying_run, tmp_path):
    """`airjet animate RUN --out a.mp4` without ffmpeg on the PATH: one line saying so (write a .gif instead).

    With ffmpeg: one video frame per drawn frame, at the drawing's size."""
    if ffmpeg_available() is None:
        with pytest.raises(Exception, match="MP4 needs ffmpeg on the PATH"):
            animate(conveying_run, tmp_path / "a.mp4")
        pytest.skip("ffmpeg is not installed (Debian: apt-get install ffmpeg); the refusal was checked")
    import subprocess

    info, = animate(conveying_run, tmp_path / "a.mp4", every=2)
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                            "stream=nb_read_frames,width,height", "-of", "json", str(tmp_path / "a.mp4")],
                           capture_output=True, text=True, check=True)
    stream = json.loads(probe.stdout)["streams"][0]
    assert int(stream["nb_read_frames"]) == info["frames"]
    assert [stream["width"], stream["height"]] == info["size_px"]


def test_in_memory_episode_without_detectors(tmp_path):
    from airjet_ctrl.randomness import CounterStream, episode_key
    from co_sim.core.controllers import make_controller
    from co_sim.core.master import Simulation

    task = get_task("stabilization")
    with Simulation(task) as sim:
        ep = sim.run(make_controller("pvf", sim), rng=CounterStream(episode_key(1)), start={"y0": 7.0}, duration=0.2)
    assert ep.sensors is None
    run = run_from_episode(ep, task, "pvf")
    info = write_animation(run, tmp_path / "m.gif", every=2)
    assert info["frames"] == len(frame_instants(len(ep.t), 2)) == len(_frames(tmp_path / "m.gif"))


def test_simulate_runs_a_local_policy_of_table1_and_animates_its_detectors(tmp_path):
    """A fully decentralized policy (airjet table1's policies/) runs in simulate on conveying-local."""
    from co_sim.cli import main
    from co_sim.core.plant import Plant
    from co_sim.studies.table1 import make_local_controller

    with Plant("surface") as plant:
        ctl = make_local_controller("soan", plant.layout)
    policy = tmp_path / "soan_run0.npz"
    ctl.save(policy, task="conveying-local", run=0)
    out = tmp_path / "run"
    assert main(["simulate", "--task", "conveying-local", "--controller", "learned", "--policy", str(policy),
                 "--duration", "0.3", "--animate", "--out", str(out)]) == 0
    run, = load_runs(out)
    assert run.sensors is not None and run.sensors.any()  # the part covers detectors from the start
    assert len(_frames(out / "animation.gif")) == len(frame_instants(len(run.t), 4))
    # a policy of another task is refused before --out is made
    assert main(["simulate", "--task", "conveying", "--controller", "learned", "--policy", str(policy),
                 "--out", str(tmp_path / "other")]) == 2
    assert not (tmp_path / "other").exists()


def test_a_still_is_the_animations_frame(conveying_run, tmp_path):
    """`airjet animate RUN --still T`: the frame of the instant nearest T, as the GIF draws it."""
    run, = load_runs(conveying_run)
    info, = animate(conveying_run, tmp_path / "s.png", still=0.1)
    assert info["instant_s"] == pytest.approx(0.1)
    write_animation(run, tmp_path / "a.gif", every=1, speed=0.5)
    still = np.asarray(Image.open(tmp_path / "s.png").convert("RGB")).astype(int)
    frame = _frames(tmp_path / "a.gif")[10]
    assert still.shape == frame.shape
    assert np.mean(np.abs(still - frame).sum(axis=2) > 60) < 0.01  # the GIF's palette aside, the same picture
    with pytest.raises(Exception, match=r"--still 5: expected a time of the run, in \[0, 0.3\] s"):
        animate(conveying_run, tmp_path / "t.png", still=5.0)
    with pytest.raises(Exception, match=r"expected a file name ending in .png \(--still writes one frame\)"):
        animate(conveying_run, tmp_path / "t.gif", still=0.1)


def test_animations_drawn_into_a_run_folder_go_with_its_run(tmp_path):
    """A file `airjet animate` draws into a run's folder is listed with the run: `simulate --force` replaces it."""
    from co_sim.cli import main

    out = tmp_path / "run"
    sim = ["simulate", "--task", "stabilization", "--controller", "pvf", "--duration", "0.2", "--out", str(out)]
    assert main(sim) == 0
    assert main(["animate", str(out)]) == 0 and main(["animate", str(out), "--still", "0.1"]) == 0
    listed = json.loads((out / ".airjet-complete").read_text())["files"]
    assert "animation.gif" in listed and "still.png" in listed
    assert main([*sim, "--force"]) == 0  # a new run: the old run's drawings go with it
    assert not (out / "animation.gif").exists() and not (out / "still.png").exists()
