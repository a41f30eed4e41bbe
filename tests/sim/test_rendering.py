import json
import os
import subprocess
import sys

import pytest

from sim import rendering


def test_egl_is_chosen_here_and_exported_for_child_processes():
    assert rendering.gl_backend() in rendering.GL_BACKENDS
    assert os.environ["MUJOCO_GL"] == rendering.gl_backend()
    assert os.environ["PYOPENGL_PLATFORM"] == rendering.gl_backend()
    assert rendering._probe("egl") is None


def test_no_working_backend_fails_with_one_clear_line(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    monkeypatch.setattr(rendering, "_probe", lambda backend: f"{backend} library not found")
    rendering.gl_backend.cache_clear()
    try:
        with pytest.raises(rendering.RenderingUnavailable) as error:
            rendering.gl_backend()
    finally:
        rendering.gl_backend.cache_clear()
    message = str(error.value)
    assert "\n" not in message
    assert "egl: egl library not found" in message and "osmesa: osmesa library not found" in message
    assert "libegl1" in message


def test_cli_turns_a_rendering_failure_into_one_line_and_exit_1():
    # An inconsistent MUJOCO_GL / PYOPENGL_PLATFORM pair forces a probe, which is made to fail.
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "glx"}
    script = (
        "import sys\n"
        "from sim import rendering\n"
        "from sim.cli import main\n"
        "rendering._probe = lambda backend: backend + ' unavailable'\n"
        "sys.exit(main(['bench', '--seconds', '0.1']))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.startswith("simuser:")]
    assert len(lines) == 1 and "no headless OpenGL backend works" in lines[0]


@pytest.mark.slow
def test_bench_prints_every_figure_as_json():
    result = subprocess.run(
        [sys.executable, "-m", "sim.cli", "bench", "--seconds", "0.6", "--envs", "4"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    figures = {row["metric"]: row for row in map(json.loads, result.stdout.splitlines())}
    assert set(figures) == {
        "raw_physics_steps_per_s",
        "physics_timer_breakdown",
        "env_steps_per_s_no_vision",
        "eye_depth_frames_per_s",
        "env_steps_per_s_depth_vision",
        "vec_env_steps_per_s_no_vision",
        "vec_env_steps_per_s_depth_vision_shared_eye",
        "cnn_gradient_steps_per_s",
    }
    for name, row in figures.items():
        if name != "physics_timer_breakdown":
            assert row["value"] > 0
    stages = figures["physics_timer_breakdown"]["value"]
    assert stages["step"]["fraction_of_step"] == 1.0
    assert 0 < stages["pos_kinematics"]["us_per_step"] < stages["step"]["us_per_step"]
    assert figures["env_steps_per_s_no_vision"]["raw_bound"] > 0
    assert figures["cnn_gradient_steps_per_s"]["default_layout_steps_per_s"] > 0
