import csv
import json
import logging
import threading

import mujoco
import numpy as np
import pytest

from sim.analysis import fit_fitts
from sim.config import ConfigError, PerceptionSettings
from sim.evaluation import evaluate, learning_curve
from sim.monitor import EvaluationStopped, UnstableSimulation
from sim.tasks import task_entry
from tests.sim.helpers import tiny_trained_run


@pytest.fixture(scope="module")
def briefly_trained(tmp_path_factory):
    return tiny_trained_run(tmp_path_factory, "pointing", {"targets_per_episode": 3}, PerceptionSettings())


def test_evaluation_writes_every_documented_file(briefly_trained, tmp_path):
    summary = evaluate(briefly_trained, tmp_path, episodes=2, rate_hz=100, seed=7)
    with open(tmp_path / "trials.csv") as file:
        rows = list(csv.DictReader(file))
    assert tuple(rows[0]) == task_entry("pointing").results.trial_columns
    assert len(rows) == 6 and {row["episode"] for row in rows} == {"0", "1"}
    for row in rows:
        assert row["hit"] in ("0", "1")
        start = np.array([float(row[f"start_{a}"]) for a in "xyz"])
        target = np.array([float(row[f"target_{a}"]) for a in "xyz"])
        assert float(row["distance_m"]) == pytest.approx(np.linalg.norm(target - start))
        assert 0.1 <= float(row["width_m"]) <= 0.3
        assert 0 < float(row["movement_time_s"]) <= float(row["trial_time_s"]) <= 4.0 + 1e-6
        # A hit's movement ends where its dwell began; a miss moves until the timeout.
        dwell_s = float(row["trial_time_s"]) - float(row["movement_time_s"])
        assert dwell_s == pytest.approx(0.5 if row["hit"] == "1" else 0.0, abs=1e-9)

    trajectories = np.load(tmp_path / "trajectories.npz")
    steps = len(trajectories["time_s"])
    for key, width in [("qpos", 16), ("joint_angles_rad", 5), ("fingertip_m", 3), ("fingertip_velocity_m_per_s", 3),
                       ("activation", 26), ("target_m", 3)]:  # fmt: skip
        assert trajectories[key].shape == (steps, width)
    assert trajectories["target_radius_m"].shape == (steps,)
    assert list(trajectories["joint_names"]) == [
        "elv_angle",
        "shoulder_elv",
        "shoulder_rot",
        "elbow_flexion",
        "pro_sup",
    ]
    # 100 Hz: consecutive samples of one trial are 10 ms apart.
    first_trial = (trajectories["episode"] == 0) & (trajectories["trial"] == 0)
    assert np.diff(trajectories["time_s"][first_trial]) == pytest.approx(0.01, abs=1e-5)

    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["task_params"]["dwell_time_s"] == 0.5
    assert "warnings" not in saved  # MuJoCo never warned
    assert saved["trials"] == 6 and saved["success_rate"] == summary["success_rate"]
    assert saved["success_rate"] == sum(int(row["hit"]) for row in rows) / 6
    for key in ("mean_trial_time_s", "fitts", "throughput", "effort", "config", "versions", "seed"):
        assert key in saved
    assert saved["seed"] == 7 and saved["rate_hz"] == 100
    # The between-targets fit leaves out each episode's first trial (it starts from the resting arm).
    later = [row for row in rows if row["trial"] != "0"]
    try:
        expected = fit_fitts(*(np.array([float(row[key]) for row in later]) for key in
                               ("distance_m", "width_m", "movement_time_s", "hit")))  # fmt: skip
    except ValueError as error:
        assert saved["fitts_between_targets"] == {"error": str(error)}
    else:
        between = saved["fitts_between_targets"]
        assert between["n_trials"] == sum(row["hit"] == "1" for row in later)
        assert between["r_squared"] == pytest.approx(expected.r_squared, nan_ok=True)
    elbow = saved["joint_angles_deg"]["elbow_flexion"]
    recorded = np.degrees(trajectories["joint_angles_rad"][:, 3])
    assert elbow["p5"] <= elbow["median"] <= elbow["p95"]
    assert elbow["median"] == pytest.approx(float(np.median(recorded)))
    assert set(saved["joint_angles_deg"]) == set(trajectories["joint_names"])


def test_a_user_is_evaluated_at_its_training_rate_unless_told(tmp_path):
    summary = evaluate("choice_reaction", tmp_path / "trained", episodes=1)  # a 20 Hz user
    assert (summary["rate_hz"], summary["trained_rate_hz"]) == (20.0, 20.0)
    assert "policy at 20 Hz (its training rate)" in (tmp_path / "trained" / "report.html").read_text()
    # It reads its target's coordinates (relative to the fingertip), and the report says so.
    assert summary["perception"] == {"kind": "privileged", "eye_channels": [], "eye_px": None, "fovea": None,
                                     "target_coordinates": True, "teacher": None}  # fmt: skip
    assert "A privileged user: it reads the target" in (tmp_path / "trained" / "report.html").read_text()
    faster = evaluate("choice_reaction", tmp_path / "faster", episodes=1, rate_hz=50)
    assert (faster["rate_hz"], faster["trained_rate_hz"]) == (50, 20.0)
    assert "policy at 50 Hz (trained at 20 Hz)" in (tmp_path / "faster" / "report.html").read_text()


def test_a_20_hz_policy_is_sampled_every_10_ms_and_acts_as_without(tmp_path, monkeypatch):
    evaluate("choice_reaction", tmp_path / "fine", episodes=2, rate_hz=20)
    monkeypatch.setattr("sim.evaluation.SAMPLE_INTERVAL_S", 1.0)  # longer than a step: control steps only
    evaluate("choice_reaction", tmp_path / "coarse", episodes=2, rate_hz=20)
    assert (tmp_path / "fine" / "trials.csv").read_text() == (tmp_path / "coarse" / "trials.csv").read_text()
    fine, coarse = np.load(tmp_path / "fine" / "trajectories.npz"), np.load(tmp_path / "coarse" / "trajectories.npz")
    for episode in (0, 1):
        times = fine["time_s"][fine["episode"] == episode]
        assert np.diff(times) == pytest.approx(0.01, abs=1e-5)
    # The control steps' samples are among the fine ones, unchanged.
    steps = fine["time_s"] * 20
    at_steps = np.isclose(steps, np.round(steps), atol=1e-4)
    np.testing.assert_array_equal(fine["qpos"][at_steps], coarse["qpos"])
    for episode in (0, 1):
        mine, theirs = fine["episode"] == episode, coarse["episode"] == episode
        # A sample inside control step k carries the trial of the record that ends the step.
        step = np.ceil(np.round(steps[mine], 4)).astype(int)
        np.testing.assert_array_equal(fine["trial"][mine], coarse["trial"][theirs][step])


def test_unknown_user_names_the_shipped_ones(tmp_path):
    with pytest.raises(ConfigError, match="no run folder or shipped user 'nobody'"):
        evaluate("nobody", tmp_path)


def test_learning_curve_scores_every_checkpoint(briefly_trained):
    points = learning_curve(briefly_trained, episodes=1, rate_hz=20)
    assert [p.step for p in points] == [128]
    assert 0.0 <= points[0].success_rate <= 1.0 and points[0].wall_time_s > 0
    lines = (briefly_trained / "curve.csv").read_text().splitlines()
    assert lines[0] == "step,wall_time_s,success_rate,mean_trial_time_s" and lines[1].startswith("128,")


def test_curve_command_prints_one_line_per_checkpoint(briefly_trained, capsys):
    from sim.cli import main

    assert main(["curve", str(briefly_trained), "--episodes", "1", "--rate-hz", "20"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and lines[0].startswith("step        128") and "success" in lines[0]


def test_evaluate_command_on_a_device_points_at_its_target_sites(briefly_trained, tmp_path, capsys):
    from sim.cli import main
    from tests.sim.test_pointing import PANEL_XML

    device = tmp_path / "panel.xml"
    device.write_text(PANEL_XML)
    out = tmp_path / "out"
    argv = ["evaluate", str(briefly_trained), "--episodes", "1", "--rate-hz", "20", "--out", str(out),
            "--device", str(device), "--device-position", "0.5,-0.1,0.05"]  # fmt: skip
    assert main(argv) == 0
    with open(out / "trials.csv") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 3
    assert {round(float(row["width_m"]), 6) for row in rows} <= {0.08, 0.14}  # the sites' diameters
    summary = json.loads((out / "summary.json").read_text())
    assert summary["variant"] == "device"
    assert summary["task_params"]["device_path"] == "panel.xml"  # the file's name, never a server path
    assert summary["task_params"]["device_position_m"] == [0.5, -0.1, 0.05]
    model = mujoco.MjModel.from_binary_path(str(out / "model.mjb"))
    assert model.site("pointing/device/target_play").id >= 0

    assert main([*argv[:-4], "--device", str(device), "--target-sites", "logo,nope"]) == 1
    assert capsys.readouterr().err.strip() == (
        "simuser: error: the device has no site 'nope'; its sites: target_play, target_stop, logo"
    )
    assert main([*argv[:-4], "--device", str(tmp_path / "missing.xml")]) == 1
    assert "no device file" in capsys.readouterr().err


def test_a_hits_movement_time_is_its_trial_time_less_the_dwell(tmp_path):
    # The shipped user hits nearly every target; the briefly trained one above mostly times out.
    evaluate("pointing", tmp_path, episodes=2, rate_hz=100, task_params={"targets_per_episode": 3, "dwell_time_s": 0.3})
    with open(tmp_path / "trials.csv") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 6 and sum(row["hit"] == "1" for row in rows) >= 4
    for row in rows:
        dwell_s = float(row["trial_time_s"]) - float(row["movement_time_s"])
        assert dwell_s == pytest.approx(0.3 if row["hit"] == "1" else 0.0, abs=1e-9)
        # Holding a 3-4 kg arm up in front of the body takes a few N·m about the shoulder, never none.
        assert 1.0 < float(row["shoulder_torque_nm"]) < 60.0
    # The dwell speed averages the samples of each hit's dwell, every one of them inside its target.
    steps = np.load(tmp_path / "trajectories.npz")
    summary = json.loads((tmp_path / "summary.json").read_text())
    speeds: dict[str, list[float]] = {}
    for row in rows:
        if row["hit"] != "1":
            continue
        in_trial = (steps["episode"] == int(row["episode"])) & (steps["trial"] == int(row["trial"]))
        times = steps["time_s"][in_trial]
        dwell = times > times[-1] - 0.3 + 1e-6
        distance = np.linalg.norm(steps["fingertip_m"][in_trial][dwell] - steps["target_m"][in_trial][dwell], axis=1)
        assert dwell.sum() == 30 and np.all(distance <= steps["target_radius_m"][in_trial][dwell] + 1e-9)
        speed = np.linalg.norm(steps["fingertip_velocity_m_per_s"][in_trial][dwell], axis=1).mean()
        radius = float(row["width_m"]) / 2
        band = next(b for b in summary["by_radius_band"] if b["radius_min_m"] <= radius < (b["radius_max_m"] or np.inf))
        speeds.setdefault(band["band"], []).append(float(speed))
    for band in summary["by_radius_band"]:
        expected = np.mean(speeds[band["band"]]) if band["band"] in speeds else None
        assert band["mean_dwell_speed_m_per_s"] == pytest.approx(expected)


class StopAfter(threading.Event):
    """A stop flag that reads as set from its ``checks + 1``-th check on: set in the middle of an episode."""

    def __init__(self, checks: int):
        super().__init__()
        self.checks_left = checks
        self.checked = 0

    def is_set(self) -> bool:
        self.checked += 1
        return self.checked > self.checks_left


def test_setting_stop_mid_episode_ends_the_evaluation_at_the_next_step(briefly_trained, tmp_path):
    stop, progress = StopAfter(20), []
    with pytest.raises(EvaluationStopped, match="stopped in episode 1 of 2"):
        evaluate(briefly_trained, tmp_path, episodes=2, rate_hz=100, stop=stop,
                 progress=lambda done, total: progress.append(done))  # fmt: skip
    assert stop.checked == 21  # checked at every step, and no step after it read as set
    assert progress == []  # still in the first episode (3 targets take at least 150 steps)
    assert not (tmp_path / "summary.json").exists()


def test_setting_stop_ends_another_tasks_evaluation_too(tmp_path):
    stop = StopAfter(5)
    with pytest.raises(EvaluationStopped, match="stopped in episode 1 of 4"):
        evaluate("tracking", tmp_path, episodes=4, rate_hz=100, stop=stop)
    assert stop.checked == 6
    assert not (tmp_path / "summary.json").exists()


def test_an_unstable_device_fails_the_evaluation_with_one_line(briefly_trained, tmp_path, caplog):
    from tests.sim.test_pointing import PANEL_XML

    # The dial's spring is a million times too stiff for its 33 g: the first step's acceleration is
    # beyond MuJoCo's limit, and MuJoCo resets the whole simulation, arm included.
    device = tmp_path / "stiff_dial.xml"
    device.write_text(PANEL_XML.replace('axis="1 0 0"/>', 'axis="1 0 0" stiffness="1e12" springref="0.5"/>'))
    with caplog.at_level(logging.WARNING, logger="sim.monitor"), pytest.raises(UnstableSimulation) as raised:
        evaluate(briefly_trained, tmp_path / "out", episodes=4, rate_hz=100,
                 task_params={"device_path": str(device), "variant": "device"})  # fmt: skip
    assert str(raised.value) == (
        "the simulation is unstable: MuJoCo had to reset it in 3 of 3 episodes (NaN, infinite or huge "
        "acceleration at joint 'pointing/device/dial'); check the device's masses, inertias, stiffness and "
        "damping: a stiff spring on a light body needs more damping or armature"
    )
    # One line per episode, each ended at its first step, instead of a line per step.
    assert [record.getMessage() for record in caplog.records] == [
        f"episode {n}: MuJoCo warned (bad_qacc in 1 of 1 steps at joint 'pointing/device/dial'), "
        "unstable: it ended there"
        for n in range(3)
    ]
    assert not (tmp_path / "out" / "summary.json").exists()
