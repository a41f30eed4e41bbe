"""The statistics and the report of a design study, on synthetic trial tables with known effects."""

import html
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from statsmodels.stats.power import TTestPower

from sim.analysis import effective_throughput, fit_fitts, previous_target_positions, shannon_id_bits
from sim.studies.report import plot_grid, write_study_report, write_tidy_trials
from sim.studies.statistics import (
    ConditionData,
    analyse,
    comparison_pairs,
    holm,
    load_condition,
    required_episodes,
    trial_table,
)

DWELL_S = 0.3
TIMEOUT_S = 4.0
REST_M = (0.2, -0.1, 0.6)
"""The fingertip before an episode's first target."""
LAYOUT_SEED = 0
"""The targets' seed, shared by all conditions as their episode seeds are."""
NOISE_S = 0.05
"""SD of the movement times about Fitts' line."""


def synthetic_trials(
    noise_seed: int,
    *,
    episodes: int = 20,
    per_episode: int = 15,
    shift_s: float = 0.0,
    slope_s_per_bit: float = 0.15,
    hit_rate: float = 0.95,
) -> pd.DataFrame:
    """A pointing trials.csv: the same targets in every condition, and movement times a + b·ID + ``shift_s`` +
    noise, hits, endpoints, effort and shoulder load drawn with ``noise_seed``."""
    layout, noise = np.random.default_rng(LAYOUT_SEED), np.random.default_rng(noise_seed)
    n = episodes * per_episode
    target = layout.uniform([0.3, -0.2, 0.8], [0.5, 0.2, 1.2], (n, 3))
    start = np.roll(target, 1, axis=0)
    start[::per_episode] = REST_M
    width = layout.choice([0.02, 0.05, 0.1], n)
    distance = np.linalg.norm(target - start, axis=1)
    hit = noise.random(n) < hit_rate
    movement_time = 0.1 + slope_s_per_bit * shannon_id_bits(distance, width) + shift_s + noise.normal(0, NOISE_S, n)
    end = target + noise.normal(0.0, 0.01, (n, 3))
    trials = pd.DataFrame({"episode": np.repeat(np.arange(episodes), per_episode),
                           "trial": np.tile(np.arange(per_episode), episodes)})  # fmt: skip
    for prefix, points in (("start", start), ("target", target)):
        for i, axis in enumerate("xyz"):
            trials[f"{prefix}_{axis}"] = points[:, i]
    trials["distance_m"], trials["width_m"] = distance, width
    trials["movement_time_s"] = np.where(hit, movement_time, TIMEOUT_S)
    trials["trial_time_s"] = np.where(hit, movement_time + DWELL_S, TIMEOUT_S)
    trials["hit"] = hit.astype(int)
    for i, axis in enumerate("xyz"):
        trials[f"end_{axis}"] = end[:, i]
    trials["effort"] = noise.normal(2.0, 0.3, n)
    trials["shoulder_torque_nm"] = noise.normal(3.0, 0.5, n)
    return trials


def condition(name: str, trials: pd.DataFrame, **parameters: float | str) -> ConditionData:
    return ConditionData(name, trials, {"trials": len(trials)}, dict(parameters))


def matched(a: pd.DataFrame, b: pd.DataFrame, column: str, hits_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A's and B's values of the trials both have, looked up by (episode, trial) without pandas' merge."""
    rows_b = {(e, t): row for e, t, row in zip(b["episode"], b["trial"], b.itertuples(), strict=True)}
    pairs = [
        (getattr(row_a, column), getattr(rows_b[(e, t)], column))
        for e, t, row_a in zip(a["episode"], a["trial"], a.itertuples(), strict=True)
        if (e, t) in rows_b and (not hits_only or (row_a.hit and rows_b[(e, t)].hit))
    ]
    values_a, values_b = np.array(pairs, dtype=float).T
    return values_a, values_b


def test_paired_difference_and_tests_are_scipys_on_the_matched_trials() -> None:
    a = synthetic_trials(1)
    # B's rows shuffled and a few missing, so only matching by (episode, trial) pairs them right.
    b = synthetic_trials(2, shift_s=0.02).drop(index=[3, 40, 41]).sample(frac=1.0, random_state=0)
    result = analyse([condition("A", a), condition("B", b)], n_resamples=200)
    metrics = result["comparisons"][0]["metrics"]
    compared = [("trial_time_s", "trial_time_s", False), ("movement_time_s", "movement_time_s", True),
                ("effort_per_trial", "effort", False)]  # fmt: skip
    for key, column, hits_only in compared:
        value_a, value_b = matched(a, b, column, hits_only)
        entry = metrics[key]
        t_test, wilcoxon = stats.ttest_rel(value_b, value_a), stats.wilcoxon(value_b, value_a)
        difference = value_b - value_a
        assert entry["pairs"] == value_a.size
        assert entry["difference"] == pytest.approx(difference.mean(), rel=1e-12)
        assert entry["statistic"] == pytest.approx(t_test.statistic, rel=1e-12)
        assert entry["p"] == pytest.approx(t_test.pvalue, rel=1e-12)
        assert entry["p_holm"] == entry["p"]  # one pair: Holm leaves it
        assert entry["wilcoxon"]["p"] == pytest.approx(wilcoxon.pvalue, rel=1e-12)
        assert entry["effect_size"] == pytest.approx(difference.mean() / difference.std(ddof=1), rel=1e-12)
    assert metrics["trial_time_s"]["pairs"] == len(a) - 3
    assert metrics["movement_time_s"]["pairs"] < metrics["trial_time_s"]["pairs"]  # both must hit


def test_holm_matches_a_hand_computed_example() -> None:
    # Sorted 0.01, 0.03, 0.04 → 3·0.01, 2·0.03, max(0.06, 1·0.04), in the order given.
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.2]) == [0.2]


def test_holm_runs_across_the_pairs_of_each_metric() -> None:
    conditions = [condition(name, synthetic_trials(seed, shift_s=0.01 * seed)) for seed, name in enumerate("ABC")]
    result = analyse(conditions, n_resamples=100)
    assert [(c["a"], c["b"]) for c in result["comparisons"]] == [("A", "B"), ("A", "C"), ("B", "C")]
    for key in ("trial_time_s", "movement_time_s", "success_rate"):
        entries = [c["metrics"][key] for c in result["comparisons"]]
        assert [e["p_holm"] for e in entries] == pytest.approx(holm([e["p"] for e in entries]))
        assert all(e["p_holm"] >= e["p"] for e in entries)
        assert [e["significant"] for e in entries] == [e["p_holm"] < 0.05 for e in entries]


def test_mcnemar_is_the_exact_binomial_tail_of_the_discordant_pairs() -> None:
    a = synthetic_trials(1, hit_rate=1.0)
    b = a.copy()
    a.loc[[5, 17], "hit"] = 0  # B hits where A missed twice
    b.loc[[1, 2, 30, 31, 32, 90, 150], "hit"] = 0  # and misses where A hit 7 times
    result = analyse([condition("A", a), condition("B", b)], n_resamples=200)
    entry = result["comparisons"][0]["metrics"]["success_rate"]
    # Two-sided: 2·P(X ≤ 2) for X ~ Binomial(9, 1/2) = 2·(1 + 9 + 36) / 512.
    assert entry["p"] == pytest.approx(2 * 46 / 512)
    assert entry["discordant"] == {"a_only": 7, "b_only": 2}
    assert entry["effect_size"] == pytest.approx((2 - 7) / len(a))
    assert entry["difference"] == pytest.approx((2 - 7) / len(a))
    assert "2 hits only in B, 7 only in A" in entry["sentence"]
    assert "−1.7 percentage points" in entry["sentence"]


def test_a_known_difference_is_found_and_its_interval_covers_it() -> None:
    a = synthetic_trials(1, hit_rate=1.0)
    b = synthetic_trials(2, hit_rate=1.0, shift_s=0.080)
    entry = analyse([condition("A", a), condition("B", b)])["comparisons"][0]["metrics"]["trial_time_s"]
    assert entry["significant"]
    assert entry["ci_low"] < 0.080 < entry["ci_high"]
    assert entry["difference"] == pytest.approx(0.080, abs=0.008)
    match = re.match(
        r"B takes (\d+) ms more per trial than A \(95 % CI (\d+)–(\d+) ms; paired t-test", entry["sentence"]
    )
    assert match, entry["sentence"]
    assert abs(int(match[1]) - 80) <= 8 and int(match[2]) < 80 < int(match[3])
    assert entry["sentence"].endswith(f"{len(a)} matched trials)")


def test_a_against_a_is_rarely_significant() -> None:
    significant = 0
    for repeat in range(40):
        a = synthetic_trials(2 * repeat + 1, episodes=8, per_episode=10)
        b = synthetic_trials(2 * repeat + 2, episodes=8, per_episode=10)
        result = analyse([condition("A", a), condition("B", b)], n_resamples=50, seed=repeat)
        significant += result["comparisons"][0]["metrics"]["trial_time_s"]["significant"]
    # At α = 0.05 a correct test is significant in 2 of 40 on average, and in more than 5 with probability 0.014
    # (binomial); "at most 2" would fail a correct test with probability 0.32.
    assert significant <= 5


def test_a_slope_difference_is_detected_and_equal_slopes_are_not() -> None:
    trials = {"A": synthetic_trials(1), "B": synthetic_trials(2), "C": synthetic_trials(3, slope_s_per_bit=0.25)}
    result = analyse([condition(name, t) for name, t in trials.items()], n_resamples=100)
    slopes = {(s["a"], s["b"]): s for s in result["fitts_slopes"]}
    assert not slopes["A", "B"]["significant"]
    for pair in (("A", "C"), ("B", "C")):
        assert slopes[pair]["significant"]
        assert slopes[pair]["ci_low"] < 0.10 < slopes[pair]["ci_high"]
        assert "C's Fitts slope is" in slopes[pair]["sentence"] and "steeper than" in slopes[pair]["sentence"]
    # The reference's slope is the least-squares slope of its hits alone, over the Shannon ID of fit_fitts.
    hits = trials["A"][trials["A"]["hit"] == 1]
    expected = np.polyfit(shannon_id_bits(hits["distance_m"], hits["width_m"]), hits["movement_time_s"], 1)[0]
    assert slopes["A", "C"]["slope_a_s_per_bit"] == pytest.approx(expected, rel=1e-9)


def test_conditions_have_their_means_and_episode_resampled_intervals() -> None:
    trials = synthetic_trials(1)
    episode_offset_s = np.random.default_rng(9).normal(0.0, 0.2, 20)
    trials["trial_time_s"] = 1.0 + np.repeat(episode_offset_s, 15)  # all the spread is between episodes
    figures = analyse([condition("A", trials)], n_resamples=300, seed=4)["conditions"]["A"]
    metrics = figures["metrics"]
    assert (figures["trials"], figures["episodes"]) == (300, 20)
    assert metrics["success_rate"]["mean"] == pytest.approx(trials["hit"].mean())
    assert metrics["movement_time_s"]["mean"] == pytest.approx(trials.loc[trials["hit"] == 1, "movement_time_s"].mean())
    assert metrics["shoulder_torque_nm"]["mean"] == pytest.approx(trials["shoulder_torque_nm"].mean())
    # Resampling episodes of equal size is resampling their means; resampling trials would give a far narrower CI.
    episode_means = trials.groupby("episode")["trial_time_s"].mean().to_numpy()
    expected = stats.bootstrap(
        (episode_means,), np.mean, n_resamples=300, rng=np.random.default_rng(4)
    ).confidence_interval
    assert metrics["trial_time_s"]["ci_low"] == pytest.approx(expected.low, rel=1e-9)
    assert metrics["trial_time_s"]["ci_high"] == pytest.approx(expected.high, rel=1e-9)
    table = trial_table(trials)
    movements = table.trial > 0
    endpoint = trials[["end_x", "end_y", "end_z"]].to_numpy()
    throughput = effective_throughput(
        previous_target_positions(table)[movements], table.target_position_m[movements], endpoint[movements],
        table.movement_time_s[movements], table.hit[movements], table.episode[movements],
    )  # fmt: skip
    assert metrics["throughput_bits_per_s"]["mean"] == pytest.approx(throughput.throughput_bits_per_s)
    low, high = metrics["throughput_bits_per_s"]["ci_low"], metrics["throughput_bits_per_s"]["ci_high"]
    assert low < throughput.throughput_bits_per_s < high
    fit = fit_fitts(trials["distance_m"], trials["width_m"], trials["movement_time_s"], trials["hit"] == 1)
    assert figures["fitts"]["b_s_per_bit"] == pytest.approx(fit.b_s_per_bit)
    assert figures["fitts"]["n_trials"] == fit.n_trials


def test_what_cannot_be_computed_is_none_or_an_error_never_nan() -> None:
    perfect = synthetic_trials(1, hit_rate=1.0).drop(columns="shoulder_torque_nm")
    hopeless = synthetic_trials(2, hit_rate=1.0).drop(columns="shoulder_torque_nm")
    hopeless["hit"] = 0
    hopeless.loc[0, "hit"] = 1
    result = analyse([condition("perfect", perfect), condition("hopeless", hopeless)], n_resamples=100)
    json.dumps(result, allow_nan=False)
    success = result["conditions"]["perfect"]["metrics"]["success_rate"]
    assert success == {"mean": 1.0, "ci_low": 1.0, "ci_high": 1.0}  # every resample hits everything
    assert "error" in result["conditions"]["hopeless"]["fitts"]
    metrics = result["comparisons"][0]["metrics"]
    assert "shoulder_torque_nm" not in metrics
    assert metrics["movement_time_s"]["error"] == "needs at least 2 matched hits, got 1"
    assert metrics["movement_time_s"]["sentence"].startswith("No comparison of movement time between perfect and")
    assert metrics["success_rate"]["significant"]
    assert "error" in result["fitts_slopes"][0]


def test_pairs_follow_the_baseline_or_the_first_of_many() -> None:
    names = [f"c{i}" for i in range(7)]
    assert comparison_pairs(names[:3]) == [("c0", "c1"), ("c0", "c2"), ("c1", "c2")]
    assert comparison_pairs(names[:3], "c1") == [("c1", "c0"), ("c1", "c2")]
    assert len(comparison_pairs(names[:6])) == 15
    assert comparison_pairs(names) == [("c0", f"c{i}") for i in range(1, 7)]
    small = [condition(name, synthetic_trials(i, episodes=4, per_episode=6)) for i, name in enumerate(names[:3])]
    with_baseline = analyse(small, baseline="c1", n_resamples=20)
    assert with_baseline["baseline"] == "c1"
    assert [(c["a"], c["b"]) for c in with_baseline["comparisons"]] == [("c1", "c0"), ("c1", "c2")]


def test_analyse_refuses_what_it_cannot_compare() -> None:
    a, b = condition("A", synthetic_trials(1)), condition("B", synthetic_trials(2))
    with pytest.raises(ValueError, match="baseline 'Z' is none of the conditions: A, B"):
        analyse([a, b], baseline="Z")
    with pytest.raises(ValueError, match="unique"):
        analyse([a, condition("A", synthetic_trials(2))])
    with pytest.raises(ValueError, match="'B' has no column width_m"):
        analyse([a, condition("B", synthetic_trials(2).drop(columns="width_m"))])
    with pytest.raises(ValueError, match="at least one condition"):
        analyse([])


def test_grid_has_the_numeric_parameters_that_vary() -> None:
    layout = [(0.4, 0.0), (0.5, 0.0), (0.4, 0.1), (0.5, 0.1)]
    conditions = [
        condition(f"p{i}", synthetic_trials(i, episodes=5), forward=f, up=u, device="knob", size=0.02)
        for i, (f, u) in enumerate(layout)
    ]
    result = analyse(conditions, n_resamples=20)
    grid = result["grid"]
    assert grid["axes"] == {"forward": [0.4, 0.5], "up": [0.0, 0.1]}  # device is text, size does not vary
    assert [cell["coordinates"] for cell in grid["cells"]] == [{"forward": f, "up": u} for f, u in layout]
    assert (
        grid["cells"][2]["means"]["movement_time_s"] == result["conditions"]["p2"]["metrics"]["movement_time_s"]["mean"]
    )
    assert analyse(conditions[:1], n_resamples=20)["grid"] is None


def test_required_episodes_is_ttest_powers_answer_and_grows_as_the_difference_shrinks() -> None:
    pilot = condition("pilot", synthetic_trials(1, episodes=12))
    sd = pilot.trials.groupby("episode")["trial_time_s"].mean().std(ddof=1)
    needed = required_episodes(pilot, 0.1)
    expected = TTestPower().solve_power(effect_size=0.1 / sd, alpha=0.05, power=0.8, alternative="two-sided")
    assert needed["episodes"] == math.ceil(expected)
    assert needed["sd_s"] == pytest.approx(sd)
    assert f"needs {needed['episodes']} episodes per condition" in needed["sentence"]
    assert "conservative stand-in" in needed["sentence"]
    sizes = [required_episodes(pilot, d)["episodes"] for d in (0.2, 0.1, 0.05, 0.02)]
    assert sizes == sorted(sizes) and sizes[0] < sizes[-1]
    assert required_episodes(pilot, 100.0)["episodes"] == 2  # a huge difference: the t-test's smallest sample


def test_required_episodes_answers_for_a_consistent_pilot_where_the_two_sided_power_is_nan() -> None:
    # A precise user's episodes differ by a few ms: d_z reaches 5-50, where scipy's noncentral t gives NaN for the
    # two-sided test's opposite tail (the power at 2 episodes is then NaN and solve_power finds no root).
    trials = synthetic_trials(1, episodes=6)
    per_episode = trials.groupby("episode")["trial_time_s"].transform("mean")
    trials["trial_time_s"] = 0.8 + (trials["trial_time_s"] - per_episode) * 0.01 + trials["episode"] * 0.01
    pilot = condition("steady", trials)
    sd = pilot.trials.groupby("episode")["trial_time_s"].mean().std(ddof=1)
    assert 0.005 < sd < 0.05
    sizes = [required_episodes(pilot, d)["episodes"] for d in (0.5, 0.2, 0.1, 0.05, 0.02, 0.01)]
    assert sizes == sorted(sizes) and sizes[0] == 2 and sizes[-1] > 2
    for difference in (0.02, 0.01):  # where the two-sided solution is computable, it is the same sample size
        expected = TTestPower().solve_power(effect_size=difference / sd, alpha=0.05, power=0.8)
        assert required_episodes(pilot, difference)["episodes"] == math.ceil(expected)


def test_required_episodes_refuses_bad_input() -> None:
    pilot = condition("pilot", synthetic_trials(1, episodes=12))
    for difference in (0.0, -0.05, math.nan):
        with pytest.raises(ValueError, match="must be a positive number of seconds"):
            required_episodes(pilot, difference)
    with pytest.raises(ValueError, match="has 2 episode\\(s\\); its between-episode SD needs at least 3"):
        required_episodes(condition("short", synthetic_trials(1, episodes=2)), 0.05)
    flat = synthetic_trials(1, episodes=5)
    flat["trial_time_s"] = 1.0
    with pytest.raises(ValueError, match="all have the same mean trial time"):
        required_episodes(condition("flat", flat), 0.05)
    with pytest.raises(ValueError, match="power must lie in"):
        required_episodes(pilot, 0.05, power=1.0)


def test_study_report_and_tidy_trials(tmp_path: Path) -> None:
    conditions = [
        condition("near", synthetic_trials(1, episodes=6), forward=0.4, up=0.0),
        condition("far", synthetic_trials(2, episodes=6, shift_s=0.1), forward=0.5, up=0.0),
        condition("high <&>", synthetic_trials(3, episodes=6).drop(columns="shoulder_torque_nm"), forward=0.4, up=0.1),
    ]
    result = analyse(conditions, n_resamples=50)
    html_path, pdf_path = write_study_report(tmp_path, result, conditions)
    page = html_path.read_text()
    sentences = [entry["sentence"] for c in result["comparisons"] for entry in c["metrics"].values()]
    assert len(sentences) == 3 * 4 + 1  # shoulder load only where both have it
    assert all(html.escape(sentence) in page for sentence in sentences)
    assert "high &lt;&amp;&gt;" in page and "<&>" not in page
    assert page.count("<svg") == 3
    assert pdf_path.read_bytes().startswith(b"%PDF")
    for name in ("differences", "fitts_by_condition", "grid"):
        assert (tmp_path / "plots" / f"{name}.svg").is_file() and (tmp_path / "plots" / f"{name}.png").is_file()
    assert not list(tmp_path.glob(".*.tmp*"))

    csv_path, parquet_path = write_tidy_trials(tmp_path, conditions)
    for table in (pd.read_parquet(parquet_path), pd.read_csv(csv_path)):
        assert list(table.columns[:3]) == ["condition", "forward", "up"]
        assert len(table) == sum(len(c.trials) for c in conditions)
        assert table.groupby("condition", sort=False).size().to_dict() == {"near": 90, "far": 90, "high <&>": 90}
        assert table.loc[table["condition"] == "far", "forward"].eq(0.5).all()
        assert table.loc[table["condition"] == "high <&>", "shoulder_torque_nm"].isna().all()


def test_a_one_axis_grid_and_a_condition_loaded_from_its_folder(tmp_path: Path) -> None:
    folder = tmp_path / "evaluation"
    folder.mkdir()
    synthetic_trials(1, episodes=4).to_csv(folder / "trials.csv", index=False)
    (folder / "summary.json").write_text(json.dumps({"trials": 60}))
    loaded = load_condition("loaded", folder, {"forward": 0.3})
    assert loaded.summary == {"trials": 60} and len(loaded.trials) == 60 and loaded.parameters == {"forward": 0.3}
    other = condition("other", synthetic_trials(2, episodes=4), forward=0.6)
    result = analyse([loaded, other], n_resamples=20)
    assert result["grid"]["axes"] == {"forward": [0.3, 0.6]}
    svg, png = plot_grid(result["grid"], tmp_path / "plots")
    assert svg.read_text().count("<path") > 0 and png.read_bytes().startswith(b"\x89PNG")
