import numpy as np
import pytest

from sim.analysis import (
    Trajectory,
    TrialTable,
    compare_minimum_jerk,
    effective_throughput,
    first_entry_index,
    fit_fitts,
    joint_angle_spread,
    mean_projection_by_width,
    minimum_jerk,
    peak_velocity_by_width,
    previous_target_positions,
    project_trajectory,
    shannon_id_bits,
)
from sim.tasks.pointing.plots import plot_fitts, plot_min_jerk, plot_projected_by_width

A_S = 0.1
B_S_PER_BIT = 0.15
START_M = np.array([0.1, -0.2, 0.3])
TARGET_M = np.array([0.5, 0.1, 0.3])  # 0.5 m from START_M


def synthetic_fitts_trials(n, noise_s, seed=0):
    rng = np.random.default_rng(seed)
    distance = rng.uniform(0.1, 0.6, n)
    width = rng.uniform(0.1, 0.3, n)
    movement_time = A_S + B_S_PER_BIT * shannon_id_bits(distance, width) + rng.normal(0.0, noise_s, n)
    return distance, width, movement_time


def straight_trajectory(progress, duration_s, start=START_M, target=TARGET_M):
    """Fingertip moving along the start→target line, ``progress`` a function of t / T from 0 to 1."""
    time = np.linspace(0.0, duration_s, 101)
    fraction = progress(time / duration_s)
    position = start + np.multiply.outer(fraction, target - start)
    velocity = np.gradient(position, time, axis=0)
    return Trajectory(time + 2.0, position, velocity)  # trials start mid-episode


def min_jerk_trajectory(duration_s):
    time = np.linspace(0.0, duration_s, 101)
    position, velocity = minimum_jerk(time, duration_s, START_M, TARGET_M)
    return Trajectory(time, position, velocity)


def test_shannon_id_uses_the_diameter():
    assert shannon_id_bits(0.3, 0.1) == pytest.approx(2.0)  # log2(3 + 1)


def test_fitts_fit_recovers_known_intercept_and_slope():
    distance, width, movement_time = synthetic_fitts_trials(2000, noise_s=0.005)
    fit = fit_fitts(distance, width, movement_time, np.ones(2000, dtype=bool))
    assert fit.a_s == pytest.approx(A_S, abs=0.005)
    assert fit.b_s_per_bit == pytest.approx(B_S_PER_BIT, abs=0.005)
    assert fit.r_squared > 0.99
    assert (fit.n_groups, fit.n_trials) == (25, 2000)
    assert fit.group_id_bits.shape == fit.group_mt_s.shape == (25,)


def test_fitts_r_squared_drops_with_large_noise():
    distance, width, movement_time = synthetic_fitts_trials(200, noise_s=0.5)
    assert fit_fitts(distance, width, movement_time, np.ones(200, dtype=bool)).r_squared < 0.7


def test_fitts_fit_ignores_missed_trials():
    distance, width, movement_time = synthetic_fitts_trials(500, noise_s=0.01)
    hits_only = fit_fitts(distance, width, movement_time, np.ones(500, dtype=bool))
    # Misses timed out at 4 s anywhere in the range would pull the line far off if they counted.
    with_misses = fit_fitts(
        np.concatenate([distance, [0.2, 0.5, 0.6]]),
        np.concatenate([width, [0.1, 0.2, 0.1]]),
        np.concatenate([movement_time, [4.0, 4.0, 4.0]]),
        np.concatenate([np.ones(500, dtype=bool), np.zeros(3, dtype=bool)]),
    )
    assert with_misses.n_trials == 500
    assert (with_misses.a_s, with_misses.b_s_per_bit) == (hits_only.a_s, hits_only.b_s_per_bit)


def test_fitts_fit_refuses_too_few_trials_or_groups():
    with pytest.raises(ValueError, match="at least 2 hit trials"):
        fit_fitts([0.3, 0.4], [0.1, 0.1], [0.5, 0.6], [True, False])
    with pytest.raises(ValueError, match="at least 2 non-empty groups"):
        fit_fitts([0.3, 0.3, 0.3], [0.1, 0.1, 0.1], [0.5, 0.6, 0.7], [True, True, True])


def test_throughput_matches_a_worked_example():
    # Sequence 1 runs back and forth between (0, 0, 0) and (0.3, 0, 0): D = 0.3 m for every trial.
    # dx = [0.01, -0.01, 0.02, 0.0], mean 0.005; deviations from it ±0.005, ±0.015:
    #   SD = sqrt((25 + 225 + 225 + 25)e-6 / 3) = 0.0129099 m, We = 4.133·SD = 0.0533568 m
    #   Ae = 0.3 + 0.005 = 0.305 m, IDe = log2(0.305 / 0.0533568 + 1) = log2(6.716235) = 2.747653 bits
    #   MT = [0.5, 0.6, 0.7, 0.6], mean 0.6 s -> TP = 2.747653 / 0.6 = 4.579421 bit/s
    # Sequence 2 alternates between (0, 0, 0) and (0, 0.2, 0): D = 0.2 m.
    # dx = [0.0, 0.02, -0.02, 0.0], mean 0: SD = sqrt(8e-4 / 3) = 0.0163299 m, We = 0.0674916 m
    #   Ae = 0.2 m, IDe = log2(0.2 / 0.0674916 + 1) = log2(3.963331) = 1.986714 bits
    #   MT = [0.4, 0.5, 0.5, 0.6], mean 0.5 s -> TP = 3.973427 bit/s
    # Mean of means: (4.579421 + 3.973427) / 2 = 4.276424 bit/s; 1 miss in 8 trials -> error rate 0.125.
    a, b, c = np.zeros(3), np.array([0.3, 0.0, 0.0]), np.array([0.0, 0.2, 0.0])
    previous = np.array([a, b, a, b, a, c, a, c])
    target = np.array([b, a, b, a, c, a, c, a])
    axis = (target - previous) / np.linalg.norm(target - previous, axis=1)[:, None]
    dx = np.array([0.01, -0.01, 0.02, 0.0, 0.0, 0.02, -0.02, 0.0])
    off_axis = np.array([0.0, 0.0, 0.03, 0.0, 0.0, 0.0, 0.0, 0.01])  # along z: must not matter
    endpoint = target + dx[:, None] * axis + off_axis[:, None] * np.array([0.0, 0.0, 1.0])
    movement_time = np.array([0.5, 0.6, 0.7, 0.6, 0.4, 0.5, 0.5, 0.6])
    hit = np.array([True] * 6 + [False, True])
    sequence = np.array([7, 7, 7, 7, 9, 9, 9, 9])

    result = effective_throughput(previous, target, endpoint, movement_time, hit, sequence)

    np.testing.assert_allclose(result.effective_width_m, [0.0533568, 0.0674916], rtol=1e-5)
    np.testing.assert_allclose(result.effective_amplitude_m, [0.305, 0.2], rtol=1e-9)
    np.testing.assert_allclose(result.effective_id_bits, [2.747653, 1.986714], rtol=1e-5)
    np.testing.assert_allclose(result.per_sequence_bits_per_s, [4.579421, 3.973427], rtol=1e-5)
    assert result.throughput_bits_per_s == pytest.approx(4.276424, rel=1e-5)
    assert result.error_rate == pytest.approx(0.125)
    np.testing.assert_array_equal(result.sequence_ids, [7, 9])


def test_throughput_refuses_a_sequence_of_one_trial():
    with pytest.raises(ValueError, match="at least 2 trials"):
        effective_throughput(np.zeros((1, 3)), [[0.3, 0.0, 0.0]], [[0.31, 0.0, 0.0]], [0.5], [True], [0])


def test_previous_targets_follow_the_trial_order_within_each_episode():
    target = np.array([[1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0], [4.0, 0, 0]])
    start = np.full((4, 3), -1.0)
    trials = TrialTable(
        episode=np.array([0, 0, 1, 0]),
        trial=np.array([1, 0, 0, 2]),
        start_position_m=start,
        target_position_m=target,
        distance_m=np.ones(4),
        width_m=np.full(4, 0.1),
        movement_time_s=np.full(4, 0.5),
        hit=np.ones(4, dtype=bool),
    )
    # Episode 0 in trial order: rows 1, 0, 3; episode 1 is row 2 alone.
    np.testing.assert_array_equal(previous_target_positions(trials), [target[1], start[1], start[2], target[0]])


def test_straight_movement_projects_from_zero_to_one():
    projection = project_trajectory(straight_trajectory(lambda tau: tau, 0.5), START_M, TARGET_M)
    assert projection.distance_m == pytest.approx(0.5)
    assert projection.time_s[0] == 0.0
    np.testing.assert_allclose(projection.position, np.linspace(0.0, 1.0, 101), atol=1e-12)
    np.testing.assert_allclose(projection.velocity_per_s, 2.0)  # the whole distance in 0.5 s


def test_sideways_motion_does_not_change_the_projection():
    straight = straight_trajectory(lambda tau: tau, 0.5)
    sideways = np.array([0.0, 0.0, 1.0]) * np.sin(np.linspace(0, np.pi, 101))[:, None] * 0.1
    curved = Trajectory(straight.time_s, straight.fingertip_position_m + sideways, straight.fingertip_velocity_m_per_s)
    np.testing.assert_allclose(
        project_trajectory(curved, START_M, TARGET_M).position,
        project_trajectory(straight, START_M, TARGET_M).position,
        atol=1e-12,
    )


def test_minimum_jerk_profile_has_rest_end_points_and_peak_speed_at_half_time():
    position, velocity = minimum_jerk([0.0, 0.25, 0.5], 0.5, 0.0, 1.0)
    np.testing.assert_allclose(position, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(velocity, [0.0, 1.875 / 0.5, 0.0])  # 30/16 D/T at the midpoint


def test_minimum_jerk_rmse_is_zero_for_a_minimum_jerk_movement_and_not_for_constant_speed():
    smooth = compare_minimum_jerk(project_trajectory(min_jerk_trajectory(0.6), START_M, TARGET_M))
    assert smooth.duration_s == pytest.approx(0.6)
    assert smooth.position_rmse < 1e-12
    assert smooth.velocity_rmse_per_s < 1e-12
    linear = compare_minimum_jerk(project_trajectory(straight_trajectory(lambda tau: tau, 0.6), START_M, TARGET_M))
    assert linear.position_rmse > 0.03
    assert linear.velocity_rmse_per_s > 0.5


def test_surge_phase_ends_at_the_first_sample_inside_the_target():
    trajectory = straight_trajectory(lambda tau: tau, 0.5)
    # 0.5 m at 0.005 m per sample; a 0.101 m radius is entered at 0.4 m, sample 80 (0.1 m would hinge on rounding).
    entry = first_entry_index(trajectory, TARGET_M, 0.101)
    assert entry == 80
    surge = compare_minimum_jerk(project_trajectory(trajectory, START_M, TARGET_M), entry)
    assert surge.duration_s == pytest.approx(0.4)
    assert surge.min_jerk_position[-1] == pytest.approx(0.8)
    assert first_entry_index(trajectory, TARGET_M + 1.0, 0.1) is None


def test_width_means_average_only_the_trials_still_running():
    short = project_trajectory(straight_trajectory(lambda tau: tau, 0.2), START_M, TARGET_M)
    long = project_trajectory(straight_trajectory(lambda tau: tau, 0.4), START_M, TARGET_M)
    wide = project_trajectory(straight_trajectory(lambda tau: tau, 0.3), START_M, TARGET_M)
    narrow_group, wide_group = mean_projection_by_width([short, long, wide], [0.1, 0.1, 0.3], n_bins=2, time_step_s=0.1)
    assert (narrow_group.n_trials, narrow_group.width_max_m, wide_group.width_min_m) == (2, 0.1, 0.3)
    np.testing.assert_allclose(narrow_group.time_s, [0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(narrow_group.n_running, [2, 2, 2, 1, 1])
    # Until 0.2 s the mean of 1/0.2 s and 1/0.4 s progress rates; afterwards the long trial alone.
    np.testing.assert_allclose(narrow_group.position, [0.0, 0.375, 0.75, 0.75, 1.0], atol=1e-9)
    np.testing.assert_allclose(narrow_group.velocity_per_s, [3.75, 3.75, 3.75, 2.5, 2.5], atol=1e-9)
    np.testing.assert_allclose(wide_group.time_s, [0.0, 0.1, 0.2, 0.3])


def test_more_distinct_widths_than_bins_fall_into_quantile_bins():
    projection = project_trajectory(straight_trajectory(lambda tau: tau, 0.2), START_M, TARGET_M)
    groups = mean_projection_by_width([projection] * 4, [0.12, 0.1, 0.3, 0.25], n_bins=2)
    assert [(g.width_min_m, g.width_max_m, g.n_trials) for g in groups] == [(0.1, 0.12, 2), (0.25, 0.3, 2)]


def test_plots_write_svg_and_png(tmp_path):
    distance, width, movement_time = synthetic_fitts_trials(200, noise_s=0.02)
    hit = np.ones(200, dtype=bool)
    trials = TrialTable(
        episode=np.arange(200) // 14,
        trial=np.arange(200) % 14,
        start_position_m=np.zeros((200, 3)),
        target_position_m=np.zeros((200, 3)),
        distance_m=distance,
        width_m=width,
        movement_time_s=movement_time,
        hit=hit,
    )
    projections = [
        project_trajectory(straight_trajectory(lambda tau: tau, duration), START_M, TARGET_M) for duration in (0.4, 0.6)
    ]
    comparison = compare_minimum_jerk(projections[0])

    written = [
        *plot_fitts(fit_fitts(distance, width, movement_time, hit), tmp_path, trials),
        *plot_projected_by_width(mean_projection_by_width(projections, [0.1, 0.3], n_bins=2), tmp_path),
        *plot_min_jerk(comparison, tmp_path / "nested"),
    ]

    assert sorted(p.suffix for p in written) == [".png", ".png", ".png", ".svg", ".svg", ".svg"]
    assert all(p.is_file() and p.stat().st_size > 0 for p in written)


def test_joint_angle_spread_gives_percentiles_in_degrees():
    # 101 steps: elbow flexion 0..100 degrees, a shoulder held at 30 degrees.
    elbow = np.radians(np.arange(101.0))
    angles = np.column_stack([np.full(101, np.radians(30.0)), elbow])
    spread = joint_angle_spread(angles, ["shoulder_elv", "elbow_flexion"])
    assert spread["elbow_flexion"] == pytest.approx({"p5": 5.0, "median": 50.0, "p95": 95.0})
    assert spread["shoulder_elv"] == pytest.approx({"p5": 30.0, "median": 30.0, "p95": 30.0})
    with pytest.raises(ValueError, match="joint angles"):
        joint_angle_spread(angles, ["only_one"])


def test_peak_velocity_per_width_bin_widest_first():
    # Minimum-jerk movements peak at 1.875 D / T halfway through: 0.4 s for the narrow targets, 0.2 s for the wide.
    slow, fast = min_jerk_trajectory(0.4), min_jerk_trajectory(0.2)
    projections = [project_trajectory(t, START_M, TARGET_M) for t in (slow, slow, fast)]
    wide, narrow = peak_velocity_by_width(projections, [0.1, 0.1, 0.3])
    assert (wide.width_min_m, wide.n_trials, narrow.width_max_m, narrow.n_trials) == (0.3, 1, 0.1, 2)
    assert wide.mean_peak_velocity_per_s == pytest.approx(1.875 / 0.2, rel=1e-3)
    assert narrow.mean_peak_velocity_per_s == pytest.approx(1.875 / 0.4, rel=1e-3)
    assert (wide.mean_time_to_peak_s, narrow.mean_time_to_peak_s) == (pytest.approx(0.1), pytest.approx(0.2))
    with pytest.raises(ValueError, match="one width per projection"):
        peak_velocity_by_width(projections, [0.1])


def test_the_radius_band_table_counts_and_averages_each_band():
    from sim.analysis import radius_band_table

    table = radius_band_table(
        radius_m=[0.01, 0.015, 0.03, 0.12, 0.12],
        hit=[1, 0, 1, 1, 1],
        movement_time_s=[0.9, 4.0, 0.6, 0.3, 0.5],
        trial_time_s=[1.4, 4.0, 1.1, 0.8, 1.0],
        overshoot_m=[0.002, np.nan, np.nan, 0.01, 0.03],
        dwell_speed_m_per_s=[0.05, np.nan, 0.2, 0.1, 0.3],
    )
    assert [band["band"] for band in table] == ["under 2 cm", "2-5 cm", "10 cm and over"]
    small, medium, large = table
    assert (small["trials"], small["success_rate"], small["mean_movement_time_s"]) == (2, 0.5, 0.9)
    assert small["mean_trial_time_s"] == pytest.approx(2.7) and small["mean_overshoot_m"] == pytest.approx(0.002)
    assert medium["mean_overshoot_m"] is None and medium["radius_max_m"] == 0.05
    assert large["mean_overshoot_m"] == pytest.approx(0.02) and large["radius_max_m"] is None
    assert (small["mean_dwell_speed_m_per_s"], medium["mean_dwell_speed_m_per_s"]) == (0.05, 0.2)
    assert large["mean_dwell_speed_m_per_s"] == pytest.approx(0.2)
