"""The replay viewer: its pure pieces with values, its pose on a tiny model, and its process (binding, idling)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import httpx
import mujoco
import numpy as np
import pytest

from frontend.viewer import READY_PREFIX
from frontend.viewer.__main__ import EXIT_ORPHANED
from frontend.viewer.pose import ReplayPose, find_target_geom
from frontend.viewer.replay import (
    ACTIVE_MUSCLE_RGB,
    RESTING_MUSCLE_RGB,
    Playback,
    ReplayDataError,
    Timeline,
    Trajectories,
    activation_bars_html,
    activation_colours,
    is_inside,
    load_outcomes,
    polyline_segments,
    segment_targets,
)
from sim.results import SHARED_TRAJECTORIES
from sim.tasks import task_entry
from tests.backend.conftest import REPO_ROOT
from tests.frontend.tiny_results import EPISODE, TIME_S, TINY_SCENE, TRIAL, tiny_trajectories, write_tiny_results

VIEWER_START_TIMEOUT_S = 60.0


def test_a_timeline_finds_segments_and_the_frame_at_a_time() -> None:
    timeline = Timeline(EPISODE, TRIAL, TIME_S)
    assert timeline.episodes() == [0, 1] and timeline.trials(1) == [0, 1]
    episode = timeline.segment(1)
    assert (episode.start, episode.stop, episode.start_time_s, episode.duration_s) == (10, 20, 0.0, pytest.approx(0.8))
    trial = timeline.segment(0, 1)
    assert (trial.start, trial.stop, trial.start_time_s, trial.duration_s) == (5, 10, 0.4, pytest.approx(0.4))
    assert timeline.frame_at(trial, 0.0) == 5
    assert timeline.frame_at(trial, 0.15) == 6
    assert timeline.frame_at(trial, 99.0) == 9
    assert timeline.frame_at(trial, -1.0) == 5
    # At a trial boundary the episode shows the new trial's first frame.
    assert timeline.frame_at(timeline.segment(0), 0.4) == 5
    assert timeline.position_of(trial, 7) == pytest.approx(0.2)
    assert all(timeline.frame_at(trial, timeline.position_of(trial, frame)) == frame for frame in range(5, 10))
    whole = timeline.segment(0)
    assert [timeline.neighbour(whole, frame, 1) for frame in (0, 3, 5, 9)] == [1, 5, 6, 9]
    assert [timeline.neighbour(whole, frame, -1) for frame in (0, 5, 6)] == [0, 3, 5]
    with pytest.raises(ReplayDataError, match="no episode 0 trial 7"):
        timeline.segment(0, 7)


def test_samples_closer_than_the_control_period_play_in_real_time() -> None:
    # A 20 Hz policy's evaluation: samples every 10 ms, five to a control step; 0.5 s of playback is frame 50.
    time_s = np.arange(101) * 0.01
    timeline = Timeline(np.zeros(101, dtype=int), np.zeros(101, dtype=int), time_s)
    episode = timeline.segment(0)
    assert episode.duration_s == pytest.approx(1.0)
    playback = Playback(duration_s=episode.duration_s, playing=True)
    playback.advance(0.5)
    assert timeline.frame_at(episode, playback.position_s) == 50
    assert timeline.frame_at(episode, 0.037) == 3 and timeline.neighbour(episode, 3, 1) == 4


def test_playback_moves_by_wall_time_times_speed_and_loops_or_stops() -> None:
    playback = Playback(duration_s=2.0, playing=True)
    playback.set_speed(4.0)
    playback.advance(0.25)
    assert playback.position_s == pytest.approx(1.0)
    playback.advance(0.5)
    assert playback.position_s == pytest.approx(1.0) and playback.playing
    playback.loop = False
    playback.advance(1.0)
    assert (playback.position_s, playback.playing) == (2.0, False)
    playback.toggle()
    assert (playback.position_s, playback.playing) == (0.0, True)
    playback.set_speed(0.25)
    playback.advance(2.0)
    assert playback.position_s == pytest.approx(0.5)
    with pytest.raises(ValueError, match=r"between 0\.25 and 4"):
        playback.set_speed(8.0)
    playback.seek(5.0)
    assert playback.position_s == 2.0


def test_activations_become_colours_and_bars() -> None:
    colours = activation_colours(np.array([0.0, 1.0, 0.5, -1.0, 2.0]))
    middle = np.rint((np.array(RESTING_MUSCLE_RGB) + np.array(ACTIVE_MUSCLE_RGB)) / 2)
    assert colours.dtype == np.uint8
    assert colours.tolist() == [list(RESTING_MUSCLE_RGB), list(ACTIVE_MUSCLE_RGB), middle.tolist(),
                                list(RESTING_MUSCLE_RGB), list(ACTIVE_MUSCLE_RGB)]  # fmt: skip
    bars = activation_bars_html(("DELT1", "<b>"), np.array([0.5, 1.0]))
    assert "width:50%" in bars and "width:100%" in bars and "0.50" in bars
    assert "&lt;b&gt;" in bars and "<b>" not in bars


def test_paths_and_targets_of_a_segment() -> None:
    segments = polyline_segments(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]]))
    assert segments.tolist() == [[[0, 0, 0], [1, 0, 0]], [[1, 0, 0], [1, 1, 0]]]
    assert polyline_segments(np.zeros((1, 3))).shape == (0, 2, 3)
    trajectories = Trajectories(**{k: v for k, v in tiny_trajectories().items() if k in Trajectories.__annotations__
                                   and k != "muscle_names"}, muscle_names=("BIC",))  # fmt: skip
    targets = segment_targets(trajectories, Timeline(EPISODE, TRIAL, TIME_S).segment(1))
    assert [(t.trial, t.position_m.tolist(), t.radius_m) for t in targets] == [
        (0, pytest.approx([0.5, 0.1, 1.0]), pytest.approx(0.05)),
        (1, pytest.approx([0.5, -0.1, 1.1]), pytest.approx(0.08)),
    ]
    assert is_inside(np.array([0.5, 0.0, 1.0]), np.array([0.5, 0.04, 1.0]), 0.05)
    assert not is_inside(np.array([0.5, 0.0, 1.0]), np.array([0.5, 0.06, 1.0]), 0.05)


def test_the_viewer_reads_only_what_the_results_schema_promises() -> None:
    from frontend.viewer import replay

    assert {*replay._ARRAYS, "muscle_names"} <= set(SHARED_TRAJECTORIES)
    # The trial outcomes it shows (load_outcomes) are pointing's.
    assert {"episode", "trial", "hit", "movement_time_s"} <= set(task_entry("pointing").results.trial_columns)


def test_stored_results_load_or_say_what_is_missing(tmp_path: Path) -> None:
    results = write_tiny_results(tmp_path / "results")
    trajectories = Trajectories.load(results / "trajectories.npz")
    assert len(trajectories) == 20 and trajectories.muscle_names == ("BIC",)
    outcomes = load_outcomes(results / "trials.csv")
    assert (outcomes[0, 0].hit, outcomes[0, 1].hit, outcomes[0, 0].movement_time_s) == (True, False, 0.35)
    assert load_outcomes(tmp_path / "none.csv") == {}
    arrays = tiny_trajectories()
    del arrays["qpos"]
    np.savez(tmp_path / "partial.npz", **arrays)
    with pytest.raises(ReplayDataError, match=r"partial\.npz lacks qpos"):
        Trajectories.load(tmp_path / "partial.npz")


def test_a_frame_poses_the_model_moves_and_sizes_the_target_and_traces_the_muscle(tmp_path: Path) -> None:
    model = mujoco.MjModel.from_xml_string(TINY_SCENE)
    trajectories = Trajectories.load(write_tiny_results(tmp_path / "results") / "trajectories.npz")
    pose = ReplayPose(model, trajectories)
    assert pose.target_geom == find_target_geom(model) == model.geom("pointing/target").id
    pose.apply(7)
    np.testing.assert_allclose(pose.data.qpos, trajectories.qpos[7])
    np.testing.assert_allclose(pose.data.mocap_pos[0], [0.5, -0.1, 1.1], atol=1e-6)
    assert model.geom_size[pose.target_geom, 0] == pytest.approx(0.08)
    segments, owners = pose.muscle_paths()
    origin, insertion = pose.data.site("user/origin").xpos, pose.data.site("user/insertion").xpos
    np.testing.assert_allclose(segments, [[origin, insertion]], atol=1e-6)
    assert owners.tolist() == [0]


def test_the_viewer_follows_its_controls(tmp_path: Path) -> None:
    import viser

    from frontend.viewer.app import STATUS_ELEMENT_ID, ReplayData, ReplayViewer

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        viewer = ReplayViewer(server, ReplayData.load(write_tiny_results(tmp_path / "results")))
        assert viewer.shown_frame == 0
        assert f'id="{STATUS_ELEMENT_ID}" data-episode="0" data-trial="0" data-frame="0"' in viewer.status.content
        assert "hit in 0.35 s" in viewer.status.content
        viewer.trial_input.value = "1"
        viewer.draw()
        assert viewer.shown_frame == 5 and 'data-trial="1"' in viewer.status.content
        assert viewer.time_input.max == pytest.approx(0.4)
        viewer.step_buttons.value = "next ▶"
        viewer.draw()
        assert viewer.shown_frame == 6
        viewer.speed_input.value = "4×"
        viewer.play_button.value = True
        viewer.draw(0.06)  # 0.24 s of the replay at 4x: from 0.1 s into the trial to 0.34 s
        assert viewer.shown_frame == 8 and viewer.play_button.label == "Pause"
        viewer.draw(0.06)  # to 0.58 s: the trial of 0.4 s started again 0.18 s ago
        assert viewer.shown_frame == 6
        viewer.play_button.value = True
        viewer.time_input.value = 0.0
        viewer.draw()
        assert viewer.shown_frame == 5
        viewer.episode_input.value = "1"
        viewer.draw()
        assert viewer.shown_frame == 10 and viewer.trial_input.value == "all"
        assert 'data-episode="1" data-trial="0"' in viewer.status.content
        assert viewer.time_input.max == pytest.approx(0.8)
    finally:
        server.stop()


def _start_viewer(results: Path, *args: str) -> tuple[subprocess.Popen[str], int]:
    process = subprocess.Popen(
        [sys.executable, "-m", "frontend.viewer", "--results", str(results), *args],
        cwd=REPO_ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert process.stdout is not None
    deadline = time.monotonic() + VIEWER_START_TIMEOUT_S
    for line in process.stdout:
        if line.startswith(READY_PREFIX):
            return process, int(line.removeprefix(READY_PREFIX))
        if time.monotonic() > deadline:
            break
    process.kill()
    pytest.fail(f"the viewer did not get ready (exit status {process.wait()})")


def _listening_addresses(port: int) -> set[str]:
    """The local addresses (hex, as /proc/net/tcp writes them) of sockets listening on ``port``."""
    addresses = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for row in Path(table).read_text().splitlines()[1:]:
            local, state = row.split()[1], row.split()[3]
            address, hex_port = local.split(":")
            if int(hex_port, 16) == port and state == "0A":
                addresses.add(address)
    return addresses


@pytest.mark.slow
def test_the_viewer_serves_on_loopback_only_and_stops_without_a_browser(tmp_path: Path) -> None:
    process, port = _start_viewer(write_tiny_results(tmp_path / "results"), "--idle-s", "2", "--no-eye")
    try:
        assert _listening_addresses(port) == {"0100007F"}  # 127.0.0.1, and nothing on 0.0.0.0 or IPv6
        page = httpx.get(f"http://127.0.0.1:{port}/", timeout=30)
        assert page.status_code == 200 and "<html" in page.text.lower()
        assert process.wait(timeout=30) == 0
    finally:
        process.kill()
        process.wait()


@pytest.mark.slow
def test_the_viewer_stops_when_its_parent_closes_stdin(tmp_path: Path) -> None:
    process, _port = _start_viewer(write_tiny_results(tmp_path / "results"), "--exit-with-stdin", "--no-eye")
    try:
        assert process.stdin is not None
        process.stdin.close()
        assert process.wait(timeout=30) == 0
    finally:
        process.kill()
        process.wait()


def test_the_viewer_refuses_a_folder_without_a_model(tmp_path: Path) -> None:
    results = write_tiny_results(tmp_path / "results")
    (results / "model.mjb").unlink()
    result = subprocess.run(
        [sys.executable, "-m", "frontend.viewer", "--results", str(results)],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 1
    assert (
        result.stderr.strip().splitlines()[-1]
        == f"replay: error: {results} has no model.mjb (the compiled scene to draw)"
    )


def test_the_viewer_does_not_outlive_a_parent_that_died_before_it_started(tmp_path: Path) -> None:
    # The parent pid is not the viewer's parent: its parent died, and the viewer now belongs to another process.
    result = subprocess.run(
        [sys.executable, "-m", "frontend.viewer", "--results", str(tmp_path), "--parent-pid", "1"],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == EXIT_ORPHANED
