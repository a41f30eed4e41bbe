import numpy as np
import pytest

from sim.control import ControlConfig, add_motor_noise, muscle_excitation, neural_effort


def test_relative_control_adds_the_clipped_action_to_the_activation_then_clips():
    activation = np.array([0.2, 0.2, 0.9, 0.1, 0.5])
    action = np.array([0.3, -0.5, 0.4, 2.5, -3.0])
    # 0.2+0.3, 0.2-0.5 -> 0, 0.9+0.4 -> 1, 0.1+clip(2.5)=1.1 -> 1, 0.5+clip(-3)=-0.5 -> 0
    np.testing.assert_allclose(muscle_excitation(action, activation, "relative"), [0.5, 0.0, 1.0, 1.0, 0.0])


def test_zero_relative_action_holds_the_activation():
    activation = np.linspace(0, 1, 26)
    np.testing.assert_array_equal(muscle_excitation(np.zeros(26), activation, "relative"), activation)


def test_absolute_control_maps_actions_onto_zero_one():
    excitation = muscle_excitation(np.array([-1.0, 0.0, 1.0, 4.0]), np.full(4, 0.7), "absolute")
    np.testing.assert_allclose(excitation, [0.0, 0.5, 1.0, 1.0])


def test_neural_effort_is_the_sum_of_squares():
    assert neural_effort(np.array([0.5, 1.0, 0.0, 0.1])) == pytest.approx(0.25 + 1.0 + 0.01)


def test_motor_noise_scales_with_the_signal_and_stays_in_range():
    rng = np.random.default_rng(0)
    excitation = np.array([0.0, 0.2, 0.8] * 20000)
    noisy = add_motor_noise(excitation, 0.1, rng)
    assert noisy.min() >= 0 and noisy.max() <= 1
    np.testing.assert_array_equal(noisy[0::3], 0.0)  # no signal, no noise
    assert np.std(noisy[1::3] - 0.2) == pytest.approx(0.02, rel=0.05)
    assert np.std(noisy[2::3] - 0.8) == pytest.approx(0.08, rel=0.05)
    np.testing.assert_array_equal(add_motor_noise(excitation, 0.0, rng), excitation)


def test_control_config_rejects_unknown_modes_and_negative_weights():
    with pytest.raises(ValueError, match="relative"):
        ControlConfig(mode="torque")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="effort_weight"):
        ControlConfig(effort_weight=-1)
