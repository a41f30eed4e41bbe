import logging
import threading

import mujoco
import pytest

from sim.config import ConfigError
from sim.monitor import EpisodeMonitor, EvaluationStopped, UnstableSimulation

# A light flap on a spring pulled towards 0.5 rad: with a huge stiffness the first step's acceleration
# is beyond MuJoCo's limit (an unstable simulation); without stiffness it just hangs there.
FLAP_XML = """<mujoco>
  <worldbody>
    <body name="flap">
      <joint name="flap" type="hinge" axis="1 0 0" springref="0.5"/>
      <geom type="capsule" fromto="0 0 0 0 0.1 0" size="0.005" mass="1e-6"/>
    </body>
  </worldbody>
</mujoco>
"""
UNSTABLE_STIFFNESS = 1e12
STEPS = 5


@pytest.fixture
def flap():
    model = mujoco.MjModel.from_xml_string(FLAP_XML)
    return model, mujoco.MjData(model)


def run_episode(monitor: EpisodeMonitor, model, data, stiffness: float) -> list[bool]:
    """Up to ``STEPS`` steps, ended by a reset as the evaluations do; what ``after_step`` said after each."""
    model.jnt_stiffness[0] = stiffness
    mujoco.mj_resetData(model, data)
    resets = []
    for _ in range(STEPS):
        mujoco.mj_step(model, data)
        resets.append(monitor.after_step())
        if resets[-1]:
            break
    monitor.end_episode()
    return resets


def test_a_minority_of_unstable_episodes_is_counted_logged_once_each_and_summarised(flap, caplog):
    model, data = flap
    with caplog.at_level(logging.WARNING, logger="sim.monitor"), EpisodeMonitor(model, data, 4, None) as monitor:
        assert run_episode(monitor, model, data, 0.0) == [False] * STEPS
        assert run_episode(monitor, model, data, UNSTABLE_STIFFNESS) == [True]  # ends at the reset
        assert run_episode(monitor, model, data, 0.0) == [False] * STEPS
        assert run_episode(monitor, model, data, 0.0) == [False] * STEPS
    assert [record.getMessage() for record in caplog.records] == [
        "episode 1: MuJoCo warned (bad_qacc in 1 of 1 steps at joint 'flap'), unstable: it ended there"
    ]
    summary = monitor.summary()
    assert summary is not None
    assert (summary["episodes"], summary["episodes_affected"], summary["episodes_unstable"]) == (4, 1, 1)
    assert summary["kinds"] == {
        "bad_qacc": {
            "meaning": "NaN, infinite or huge acceleration",
            "episodes": 1,
            "steps": 1,
            "where": ["joint 'flap'"],
        }
    }
    assert summary["message"].startswith(
        "The simulation was unstable in 1 of 4 episodes (NaN, infinite or huge acceleration at joint 'flap'): "
        "MuJoCo reset it and each of those episodes ended there"
    )
    assert "check the device's masses, inertias, stiffness and damping" in summary["message"]


def test_every_unstable_step_counts_though_mujoco_keeps_its_counter_at_one(flap):
    model, data = flap
    with EpisodeMonitor(model, data, 1, None) as monitor:
        model.jnt_stiffness[0] = UNSTABLE_STIFFNESS
        for _ in range(3):  # not ended at the reset: each step is unstable again
            mujoco.mj_step(model, data)
            assert monitor.after_step()
        assert monitor.summary() is None  # the episode has not ended
        with pytest.raises(UnstableSimulation):
            monitor.end_episode()
    summary = monitor.summary()
    assert summary is not None and summary["kinds"]["bad_qacc"]["steps"] == 3


def test_most_episodes_unstable_fails_at_once_with_one_line(flap):
    model, data = flap
    with EpisodeMonitor(model, data, 3, None) as monitor:
        run_episode(monitor, model, data, UNSTABLE_STIFFNESS)  # 1 of 3: not yet most
        with pytest.raises(UnstableSimulation) as raised:
            run_episode(monitor, model, data, UNSTABLE_STIFFNESS)
    assert isinstance(raised.value, ConfigError)  # the worker fails the job with the message
    assert str(raised.value) == (
        "the simulation is unstable: MuJoCo had to reset it in 2 of 2 episodes (NaN, infinite or huge "
        "acceleration at joint 'flap'); check the device's masses, inertias, stiffness and damping: a stiff "
        "spring on a light body needs more damping or armature"
    )


def test_mujoco_prints_and_logs_nothing_itself_while_monitored(flap, capfd, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    model, data = flap
    before = mujoco.get_mju_user_warning()
    with EpisodeMonitor(model, data, 10, None) as monitor:
        for _ in range(3):
            run_episode(monitor, model, data, UNSTABLE_STIFFNESS)
    captured = capfd.readouterr()
    assert "unstable" not in captured.out + captured.err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert mujoco.get_mju_user_warning() is before


def test_a_clean_run_has_no_warnings_entry(flap):
    model, data = flap
    with EpisodeMonitor(model, data, 2, None) as monitor:
        run_episode(monitor, model, data, 0.0)
        run_episode(monitor, model, data, 0.0)
    assert monitor.summary() is None


def test_the_stop_flag_ends_at_the_next_step(flap):
    model, data = flap
    stop = threading.Event()
    with EpisodeMonitor(model, data, 5, stop) as monitor:
        mujoco.mj_step(model, data)
        assert not monitor.after_step()
        stop.set()
        mujoco.mj_step(model, data)
        with pytest.raises(EvaluationStopped, match="stopped in episode 1 of 5"):
            monitor.after_step()
