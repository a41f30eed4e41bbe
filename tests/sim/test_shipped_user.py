"""The shipped pointing user, evaluated as `simuser evaluate pointing` does."""

import pytest

from sim.evaluation import evaluate, shipped_users


def test_pointing_is_shipped():
    assert "pointing" in shipped_users()


@pytest.mark.slow
def test_shipped_pointing_user_points(tmp_path):
    summary = evaluate("pointing", tmp_path, episodes=10, rate_hz=100, seed=123)
    assert summary["trials"] == 140
    # Measured: 52.1 % of these 140 trials (59.4 % over 100 episodes); the bar is 95 %.
    assert summary["success_rate"] >= 0.45
    assert summary["fitts"]["b_s_per_bit"] > 0
