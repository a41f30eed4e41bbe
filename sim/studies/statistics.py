"""The statistics of a design study: each condition's figures with confidence intervals, and paired comparisons.

A study is a set of conditions, each a full pointing evaluation (a results folder of :mod:`sim.evaluation`), all
run with the same episode seeds. Trial k of episode e in one condition is therefore *matched* with trial k of
episode e in another: a paired design.

Confidence intervals are bootstrap intervals from ``scipy.stats.bootstrap`` with the BCa method (bias-corrected
and accelerated), at the level ``1 − alpha``. They resample *episodes*, not trials, since the trials of one
episode are correlated (the same arm, the same drift): a resample draws episodes with replacement and pools their
trials, so a mean is Σ per-episode sums / Σ per-episode counts. A paired difference is resampled the same way,
episodes of matched pairs.

The paired tests (``ttest_rel`` and ``wilcoxon`` on the matched trials, the exact McNemar test on their hits) take
the matched trials as independent pairs. Trials within an episode are correlated, so these p-values can be
smaller than a test over episodes would give; where the two disagree, the episode-resampled interval is the more
cautious figure. p-values are Holm-corrected across the comparisons of one metric.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.power import TTestPower

from sim import analysis
from sim.results import SUMMARY, TRIALS

MAX_ALL_PAIRS = 6
"""Up to this many conditions without a baseline, every pair is compared; beyond, each against the first
(7 conditions would already give 21 pairs, and Holm's correction over them would hide all but huge effects)."""
MIN_PILOT_EPISODES = 3
"""Episodes a pilot needs for `required_episodes`: an SD from two has one degree of freedom and is mostly noise."""
MIN_STUDY_EPISODES = 2
"""The fewest episodes a paired t-test can use."""
MIN_SLOPE_HITS = 3
"""Hits each condition needs for its slope in the interaction model, which has 4 coefficients."""
SHOULDER_TORQUE = "shoulder_torque_nm"
"""The optional column of the shoulder joints' mean absolute torque over a trial."""
THROUGHPUT = "throughput_bits_per_s"
SLOPE_TERM = "id_bits:C(condition)[T.B]"
"""The interaction coefficient of the slope model: B's slope minus A's (A, the reference, is labelled "A")."""
POINTING_COLUMNS = (
    "episode", "trial", "start_x", "start_y", "start_z", "target_x", "target_y", "target_z", "distance_m", "width_m",
    "movement_time_s", "trial_time_s", "hit", "end_x", "end_y", "end_z", "effort",
)  # fmt: skip
"""The columns of a pointing evaluation's trials.csv that the analysis reads."""

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ConditionData:
    """One condition of a study: its evaluation's trials and summary, and what sets it apart from the others."""

    name: str
    trials: pd.DataFrame
    """The rows of its trials.csv."""
    summary: dict[str, Any]
    """Its summary.json."""
    parameters: dict[str, float | str] = field(default_factory=dict)
    """What distinguishes the condition, e.g. ``{"device_position_m.forward": 0.5}``; may be empty."""


def load_condition(name: str, results_dir: Path, parameters: Mapping[str, float | str] | None = None) -> ConditionData:
    """The condition ``name`` from the results folder of its evaluation."""
    summary = json.loads((results_dir / SUMMARY).read_text())
    return ConditionData(name, pd.read_csv(results_dir / TRIALS), summary, dict(parameters or {}))


@dataclass(frozen=True)
class Metric:
    """A per-trial figure that conditions are compared on, and how a difference in it reads."""

    key: str
    """Its key in the analysis; a mean per trial in the column's unit."""
    column: str
    """The trials.csv column."""
    label: str
    more: str
    """The sentence when B's mean is higher, with ``{a}``, ``{b}`` and ``{amount}``."""
    less: str
    hits_only: bool = False
    binary: bool = False
    """0/1 values, compared with McNemar's test rather than a t-test."""
    scale: float = 1.0
    """From the column's unit to the sentences' ``unit``."""
    unit: str = ""
    number_format: str = "#.3g"
    """Three significant digits, trailing zeros kept, unless the metric says otherwise."""


SUCCESS = Metric(
    "success_rate",
    "hit",
    "success rate",
    scale=100.0,
    unit="percentage points",
    number_format=".1f",
    more="{b} hits {amount} more of the targets than {a}",
    less="{b} hits {amount} fewer of the targets than {a}",
    binary=True,
)
MOVEMENT_TIME = Metric(
    "movement_time_s",
    "movement_time_s",
    "movement time",
    scale=1000.0,
    unit="ms",
    number_format=".0f",
    more="{b}'s hits take {amount} more movement time than {a}'s",
    less="{b}'s hits take {amount} less movement time than {a}'s",
    hits_only=True,
)
TRIAL_TIME = Metric(
    "trial_time_s",
    "trial_time_s",
    "trial time",
    scale=1000.0,
    unit="ms",
    number_format=".0f",
    more="{b} takes {amount} more per trial than {a}",
    less="{b} takes {amount} less per trial than {a}",
)
EFFORT = Metric(
    "effort_per_trial",
    "effort",
    "effort per trial",
    more="{b} costs {amount} more effort per trial than {a}",
    less="{b} costs {amount} less effort per trial than {a}",
)
SHOULDER_LOAD = Metric(
    SHOULDER_TORQUE,
    SHOULDER_TORQUE,
    "shoulder load",
    unit="N·m",
    number_format=".2f",
    more="{b} loads the shoulder {amount} more than {a}",
    less="{b} loads the shoulder {amount} less than {a}",
)
COMPARED_METRICS = (TRIAL_TIME, MOVEMENT_TIME, SUCCESS, EFFORT, SHOULDER_LOAD)
"""The metrics of the comparisons, in reading order; shoulder load only where both conditions have its column."""


def analyse(
    conditions: Sequence[ConditionData],
    *,
    alpha: float = 0.05,
    n_resamples: int = 2000,
    seed: int = 0,
    baseline: str | None = None,
) -> dict[str, Any]:
    """The study's statistics as JSON-ready data (no NaN: what cannot be computed is None or an ``error``).

    ``conditions``: per condition, its trials, episodes, parameters, the means with CIs of success rate, movement
    time (hits), trial time, effective throughput (ISO 9241-9, between targets as the evaluation computes it),
    effort per trial and, where its trials have the column, shoulder load; and its Fitts fit (the paper's method).
    ``comparisons``: every pair, A before B in the order given (or each condition against ``baseline``; with more
    than `MAX_ALL_PAIRS` conditions and no baseline, against the first), per metric the matched pairs, B − A with
    its CI, the paired test, effect size, Holm-corrected p and a sentence. ``fitts_slopes``: per pair, B's Fitts
    slope minus A's from one OLS over both conditions' hits. ``grid``: the numeric parameters that vary, for
    heatmaps, or None.
    """
    names = [condition.name for condition in conditions]
    _check_conditions(conditions)
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha}")
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be positive, got {n_resamples}")
    pairs = comparison_pairs(names, baseline)
    by_name = {condition.name: condition for condition in conditions}
    bootstrap = _Bootstrap(1.0 - alpha, n_resamples, seed)
    figures = {condition.name: _condition_figures(condition, bootstrap) for condition in conditions}

    comparisons: list[dict[str, Any]] = [{"a": a, "b": b, "metrics": {}} for a, b in pairs]
    matched = [matched_trials(by_name[a].trials, by_name[b].trials) for a, b in pairs]
    for metric in COMPARED_METRICS:
        compared = [
            (comparison, trials)
            for comparison, trials in zip(comparisons, matched, strict=True)
            if f"{metric.column}_a" in trials and f"{metric.column}_b" in trials
        ]
        entries = [_compare(metric, trials, bootstrap) for _, trials in compared]
        _set_holm(entries, alpha)
        for (comparison, _), entry in zip(compared, entries, strict=True):
            entry["sentence"] = _sentence(metric, comparison["a"], comparison["b"], entry, bootstrap.level)
            comparison["metrics"][metric.key] = entry

    slopes = [_slope_difference(a, b, by_name[a].trials, by_name[b].trials, alpha) for a, b in pairs]
    _set_holm(slopes, alpha)
    for slope in slopes:
        slope["sentence"] = _slope_sentence(slope, bootstrap.level)
    return {
        "alpha": alpha,
        "confidence_level": bootstrap.level,
        "bootstrap": {"method": "BCa", "resamples": n_resamples, "seed": seed, "resampled": "episodes"},
        "baseline": _baseline(names, baseline),
        "conditions": figures,
        "comparisons": comparisons,
        "fitts_slopes": slopes,
        "grid": _grid(conditions, figures),
    }


def comparison_pairs(names: Sequence[str], baseline: str | None = None) -> list[tuple[str, str]]:
    """The (A, B) pairs a study compares: each condition against ``baseline``; without one, every pair in the order
    given, or with more than `MAX_ALL_PAIRS` conditions each against the first."""
    compared_with = _baseline(names, baseline)
    if compared_with is None:
        return list(combinations(names, 2))
    return [(compared_with, name) for name in names if name != compared_with]


def _baseline(names: Sequence[str], baseline: str | None) -> str | None:
    """The condition all others are compared with, if there is one."""
    if baseline is not None and baseline not in names:
        raise ValueError(f"baseline {baseline!r} is none of the conditions: {', '.join(names)}")
    if baseline is None and len(names) > MAX_ALL_PAIRS:
        return names[0]
    return baseline


def _check_conditions(conditions: Sequence[ConditionData]) -> None:
    names = [condition.name for condition in conditions]
    if not conditions:
        raise ValueError("a study needs at least one condition")
    if len(set(names)) != len(names) or not all(names):
        raise ValueError(f"condition names must be unique and non-empty, got {names}")
    for condition in conditions:
        missing = [column for column in POINTING_COLUMNS if column not in condition.trials]
        if missing:
            raise ValueError(f"condition {condition.name!r} has no column {', '.join(missing)} in its trials")
        if condition.trials.empty:
            raise ValueError(f"condition {condition.name!r} has no trials")


@dataclass(frozen=True)
class _Bootstrap:
    """How the confidence intervals are drawn; each interval starts from ``seed``, so each is reproducible alone."""

    level: float
    n_resamples: int
    seed: int

    def episode_mean(self, values: npt.ArrayLike, episodes: npt.ArrayLike) -> dict[str, float | None]:
        """The mean of ``values`` over all rows, with its CI from resampling episodes (Σ sums / Σ counts)."""
        values = np.asarray(values, dtype=float)
        if values.size == 0:
            return {"mean": None, "ci_low": None, "ci_high": None}
        _, episode_of = np.unique(np.asarray(episodes), return_inverse=True)
        sums: FloatArray = np.bincount(episode_of, weights=values).astype(float)
        counts: FloatArray = np.bincount(episode_of).astype(float)
        mean = float(sums.sum() / counts.sum())
        low, high = self.interval(sums, counts, mean)
        return {"mean": mean, "ci_low": low, "ci_high": high}

    def interval(self, sums: FloatArray, counts: FloatArray, mean: float) -> tuple[float | None, float | None]:
        """The BCa interval of Σ sums / Σ counts over episodes drawn with replacement (one entry per episode)."""
        if sums.size < 2:
            return None, None
        if np.allclose(sums / counts, mean, rtol=0.0, atol=1e-12 * max(1.0, abs(mean))):
            return mean, mean  # every resample has this mean; BCa would divide by zero
        with warnings.catch_warnings():
            # Few distinct episode values can leave BCa without an interval: NaN, which becomes None.
            warnings.simplefilter("ignore", stats.DegenerateDataWarning)
            result = stats.bootstrap(
                (sums, counts),
                _pooled_mean,
                n_resamples=self.n_resamples,
                paired=True,
                vectorized=True,
                confidence_level=self.level,
                method="BCa",
                rng=np.random.default_rng(self.seed),
            )
        return _finite(result.confidence_interval.low), _finite(result.confidence_interval.high)


def _pooled_mean(sums: FloatArray, counts: FloatArray, axis: int = -1) -> FloatArray:
    return np.asarray(np.sum(sums, axis=axis) / np.sum(counts, axis=axis))


def _finite(value: Any) -> float | None:
    number = float(value)
    return number if math.isfinite(number) else None


def _condition_figures(condition: ConditionData, bootstrap: _Bootstrap) -> dict[str, Any]:
    trials = condition.trials
    metrics: dict[str, Any] = {}
    for metric in (SUCCESS, MOVEMENT_TIME, TRIAL_TIME):
        rows = _rows(trials, metric)
        metrics[metric.key] = bootstrap.episode_mean(rows[metric.column], rows["episode"])
    metrics[THROUGHPUT] = _throughput(trials, bootstrap)
    for metric in (EFFORT, SHOULDER_LOAD):
        if metric.column in trials:
            metrics[metric.key] = bootstrap.episode_mean(trials[metric.column], trials["episode"])
    return {
        "parameters": dict(condition.parameters),
        "trials": len(trials),
        "episodes": int(trials["episode"].nunique()),
        "metrics": metrics,
        "fitts": _fitts(trials),
    }


def _rows(trials: pd.DataFrame, metric: Metric) -> pd.DataFrame:
    return trials[trials["hit"].astype(bool)] if metric.hits_only else trials


def trial_table(trials: pd.DataFrame) -> analysis.TrialTable:
    """The `sim.analysis` table of a trials.csv's rows."""

    def points(prefix: str) -> FloatArray:
        return trials[[f"{prefix}_{axis}" for axis in "xyz"]].to_numpy(dtype=float)

    return analysis.TrialTable(
        episode=trials["episode"].to_numpy(),
        trial=trials["trial"].to_numpy(),
        start_position_m=points("start"),
        target_position_m=points("target"),
        distance_m=trials["distance_m"].to_numpy(dtype=float),
        width_m=trials["width_m"].to_numpy(dtype=float),
        movement_time_s=trials["movement_time_s"].to_numpy(dtype=float),
        hit=trials["hit"].to_numpy(dtype=bool),
        endpoint_m=points("end"),
    )


def _throughput(trials: pd.DataFrame, bootstrap: _Bootstrap) -> dict[str, Any]:
    """ISO throughput between targets (each episode's first trial, from the resting arm, left out, as the pointing
    evaluation does); it is a mean of per-episode throughputs, so its CI resamples those."""
    table = trial_table(trials)
    movements = table.trial > 0
    try:
        throughput = analysis.effective_throughput(
            analysis.previous_target_positions(table)[movements],
            table.target_position_m[movements],
            trials[["end_x", "end_y", "end_z"]].to_numpy(dtype=float)[movements],
            table.movement_time_s[movements],
            table.hit[movements],
            table.episode[movements],
        )
    except ValueError as error:
        return {"mean": None, "ci_low": None, "ci_high": None, "error": str(error)}
    per_sequence = throughput.per_sequence_bits_per_s
    low, high = bootstrap.interval(per_sequence, np.ones_like(per_sequence), throughput.throughput_bits_per_s)
    return {"mean": throughput.throughput_bits_per_s, "ci_low": low, "ci_high": high}


def _fitts(trials: pd.DataFrame) -> dict[str, Any]:
    try:
        fit = analysis.fit_fitts(
            trials["distance_m"], trials["width_m"], trials["movement_time_s"], trials["hit"].astype(bool)
        )
    except ValueError as error:
        return {"error": str(error)}
    return {
        "a_s": fit.a_s,
        "b_s_per_bit": fit.b_s_per_bit,
        "r_squared": _finite(fit.r_squared),
        "n_groups": fit.n_groups,
        "n_trials": fit.n_trials,
    }


def matched_trials(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """The trials of A and B with the same episode and trial index, the compared columns side by side as
    ``<column>_a`` and ``<column>_b`` (those that both tables have)."""
    columns = ["episode", "trial", *(m.column for m in COMPARED_METRICS if m.column in a and m.column in b)]
    return a[columns].merge(b[columns], on=["episode", "trial"], suffixes=("_a", "_b"), validate="one_to_one")


def _compare(metric: Metric, matched: pd.DataFrame, bootstrap: _Bootstrap) -> dict[str, Any]:
    """One metric of one pair; ``p_holm``, ``significant`` and the sentence follow once all pairs are in."""
    both_hit = matched["hit_a"].astype(bool) & matched["hit_b"].astype(bool)
    merged = matched[both_hit] if metric.hits_only else matched
    value_a = merged[f"{metric.column}_a"].to_numpy(dtype=float)
    value_b = merged[f"{metric.column}_b"].to_numpy(dtype=float)
    pairs = len(merged)
    entry: dict[str, Any] = {
        "pairs": pairs,
        "mean_a": float(value_a.mean()) if pairs else None,
        "mean_b": float(value_b.mean()) if pairs else None,
    }
    if pairs < 2:
        what = "hits" if metric.hits_only else "trials"
        return {
            **entry,
            "difference": None,
            "ci_low": None,
            "ci_high": None,
            "p": None,
            "error": f"needs at least 2 matched {what}, got {pairs}",
        }
    interval = bootstrap.episode_mean(value_b - value_a, merged["episode"])
    entry.update(difference=interval["mean"], ci_low=interval["ci_low"], ci_high=interval["ci_high"])
    test = _mcnemar(value_a, value_b) if metric.binary else _paired_t_test(value_a, value_b)
    return {**entry, **test}


def _mcnemar(value_a: FloatArray, value_b: FloatArray) -> dict[str, Any]:
    """McNemar's exact test of matched hits: with no difference, each discordant pair is B's hit with chance 1/2."""
    b_only = int(np.sum((value_b == 1) & (value_a == 0)))
    a_only = int(np.sum((value_a == 1) & (value_b == 0)))
    p = float(stats.binomtest(b_only, b_only + a_only, 0.5).pvalue) if b_only + a_only else 1.0
    return {
        "test": "exact McNemar test",
        "statistic": b_only,
        "p": p,
        "discordant": {"a_only": a_only, "b_only": b_only},
        "effect_size": float(np.mean(value_b - value_a)),
        "effect_size_kind": "difference in proportions",
    }


def _paired_t_test(value_a: FloatArray, value_b: FloatArray) -> dict[str, Any]:
    """The paired t-test of B − A, Wilcoxon's signed-rank test beside it, and Cohen's d_z = mean / SD of B − A."""
    difference = value_b - value_a
    spread = float(np.std(difference, ddof=1))
    t_statistic: float | None = None
    p: float | None = None
    wilcoxon_statistic: float | None = None
    wilcoxon_p: float | None = None
    if np.any(difference):  # with identical values, neither test has anything to go on
        t_test = stats.ttest_rel(value_b, value_a)
        wilcoxon = stats.wilcoxon(value_b, value_a)
        t_statistic, p = _finite(t_test.statistic), _finite(t_test.pvalue)
        wilcoxon_statistic, wilcoxon_p = _finite(wilcoxon.statistic), _finite(wilcoxon.pvalue)
    return {
        "test": "paired t-test",
        "statistic": t_statistic,
        "p": p,
        "wilcoxon": {"statistic": wilcoxon_statistic, "p": wilcoxon_p},
        "effect_size": float(np.mean(difference)) / spread if spread > 0 else None,
        "effect_size_kind": "d_z",
    }


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm-corrected p-values (statsmodels' ``multipletests``), in the order given."""
    if len(p_values) < 2:
        # One p-value is its own correction, and statsmodels' Holm runs a full gc.collect() per call (0.1 s
        # in a process that has loaded torch), which a study of two conditions would pay for every metric.
        return [float(p) for p in p_values]
    return [float(p) for p in multipletests(p_values, method="holm")[1]]


def _set_holm(entries: Sequence[dict[str, Any]], alpha: float) -> None:
    """Set ``p_holm`` and ``significant`` of each entry, Holm-corrected across those with a p-value."""
    tested = [entry for entry in entries if entry.get("p") is not None]
    for entry in entries:
        entry["p_holm"], entry["significant"] = None, False
    for entry, p_holm in zip(tested, holm([entry["p"] for entry in tested]), strict=True):
        entry["p_holm"], entry["significant"] = p_holm, p_holm < alpha


def format_number(value: float, number_format: str, signed: bool = False) -> str:
    """``value`` in ``number_format`` (e.g. ``".0f"``), with a real minus sign; ``signed`` adds a plus sign."""
    text = f"{value:{'+' if signed else ''}{number_format}}"
    return text.replace("-", "−")


def format_amount(value: float, unit: str, number_format: str, signed: bool = False) -> str:
    """`format_number` followed by ``unit``, if any."""
    return format_number(value, number_format, signed) + (f" {unit}" if unit else "")


def _p_text(p: float | None) -> str:
    if p is None:
        return "no p-value"
    return "Holm-corrected p < 0.001" if p < 0.001 else f"Holm-corrected p = {p:.3f}"


def _interval_text(low: float | None, high: float | None, unit: str, number_format: str, level: float) -> str:
    if low is None or high is None:
        return f"no {100 * level:g} % CI"
    separator = " to " if min(low, high) < 0 else "–"  # "−12–−3 ms" would read as a subtraction
    return (
        f"{100 * level:g} % CI {format_number(low, number_format)}{separator}{format_amount(high, unit, number_format)}"
    )


def _sentence(metric: Metric, a: str, b: str, entry: dict[str, Any], level: float) -> str:
    """The comparison in one plain sentence, in the metric's unit (ms for times, percentage points for success)."""
    if "error" in entry:
        return f"No comparison of {metric.label} between {a} and {b}: it {entry['error']}."
    scale, unit, number_format = metric.scale, metric.unit, metric.number_format
    difference = entry["difference"] * scale
    low, high = (None if x is None else x * scale for x in (entry["ci_low"], entry["ci_high"]))
    if metric.binary:
        discordant = entry["discordant"]
        detail = f"{discordant['b_only']} hits only in {b}, {discordant['a_only']} only in {a}"
    else:
        d_z = entry["effect_size"]
        shown = "—" if d_z is None else format_number(abs(d_z) if entry["significant"] else d_z, ".2f")
        detail = f"d_z = {shown}"
    matched = f"{entry['pairs']} matched {'hits' if metric.hits_only else 'trials'}"
    test = f"{entry['test']}, {_p_text(entry['p_holm'])}, {detail}, {matched}"
    if entry["significant"]:
        if difference < 0 and low is not None and high is not None:
            low, high = -high, -low
        template = metric.more if difference > 0 else metric.less
        amount = format_amount(abs(difference), unit, number_format)
        interval = _interval_text(low, high, unit, number_format, level)
        return f"{template.format(a=a, b=b, amount=amount)} ({interval}; {test})"
    change = format_amount(difference, unit, number_format, signed=True)
    interval = _interval_text(low, high, unit, number_format, level)
    return f"No significant difference in {metric.label} between {a} and {b}: {b} − {a} = {change} ({interval}; {test})"


def _slope_difference(a: str, b: str, a_trials: pd.DataFrame, b_trials: pd.DataFrame, alpha: float) -> dict[str, Any]:
    """B's Fitts slope minus A's: the interaction of one OLS ``MT ~ ID * condition`` over both conditions' hit trials.

    ID is the Shannon index of `sim.analysis.fit_fitts`, log2(D / W + 1). The fit runs over single hits, not the
    group means of `fit_fitts`, so its slopes differ a little from the conditions' ``fitts`` entries.
    """
    frames = []
    for label, trials in (("A", a_trials), ("B", b_trials)):
        hits = trials[trials["hit"].astype(bool)]
        id_bits = analysis.shannon_id_bits(hits["distance_m"], hits["width_m"])
        frames.append(
            pd.DataFrame(
                {"id_bits": id_bits, "movement_time_s": hits["movement_time_s"].to_numpy(), "condition": label}
            )
        )
    entry: dict[str, Any] = {"a": a, "b": b, "hits_a": len(frames[0]), "hits_b": len(frames[1]), "p": None}
    for name, frame in zip((a, b), frames, strict=True):
        if len(frame) < MIN_SLOPE_HITS or np.ptp(frame["id_bits"]) == 0:
            entry["error"] = f"{name} needs at least {MIN_SLOPE_HITS} hits of different difficulty for a slope"
            return entry
    model = smf.ols("movement_time_s ~ id_bits * C(condition)", pd.concat(frames, ignore_index=True)).fit()
    low, high = model.conf_int(alpha).loc[SLOPE_TERM]
    slope_a = float(model.params["id_bits"])
    return {
        **entry,
        "slope_a_s_per_bit": slope_a,
        "slope_b_s_per_bit": slope_a + float(model.params[SLOPE_TERM]),
        "difference_s_per_bit": float(model.params[SLOPE_TERM]),
        "ci_low": _finite(low),
        "ci_high": _finite(high),
        "p": _finite(model.pvalues[SLOPE_TERM]),
    }


def _slope_sentence(entry: dict[str, Any], level: float) -> str:
    a, b = entry["a"], entry["b"]
    if "error" in entry:
        return f"No comparison of the Fitts slopes of {a} and {b}: {entry['error']}."
    difference, low, high = (entry[key] * 1000.0 for key in ("difference_s_per_bit", "ci_low", "ci_high"))
    details = f"OLS interaction, {_p_text(entry['p_holm'])}, {entry['hits_a'] + entry['hits_b']} hits"
    if entry["significant"]:
        steeper = "steeper" if difference > 0 else "shallower"
        low, high = (low, high) if difference > 0 else (-high, -low)
        interval = _interval_text(low, high, "ms/bit", ".0f", level)
        amount = format_amount(abs(difference), "ms/bit", ".0f")
        return f"{b}'s Fitts slope is {amount} {steeper} than {a}'s ({interval}; {details})"
    change = format_amount(difference, "ms/bit", ".0f", signed=True)
    interval = _interval_text(low, high, "ms/bit", ".0f", level)
    return f"No significant difference in Fitts slope between {a} and {b}: {b} − {a} = {change} ({interval}; {details})"


def _grid(conditions: Sequence[ConditionData], figures: dict[str, Any]) -> dict[str, Any] | None:
    """The numeric parameters whose values differ between conditions, as axes, and each condition as a cell."""
    keys = list(dict.fromkeys(key for condition in conditions for key in condition.parameters))
    axes = {}
    for key in keys:
        values = [condition.parameters.get(key) for condition in conditions]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values) and len(set(values)) > 1:
            axes[key] = sorted({float(v) for v in values})  # type: ignore[arg-type]
    if not axes:
        return None
    cells = [
        {
            "condition": condition.name,
            "coordinates": {key: float(condition.parameters[key]) for key in axes},
            "means": {key: value["mean"] for key, value in figures[condition.name]["metrics"].items()},
        }
        for condition in conditions
    ]
    return {"axes": axes, "cells": cells}


def required_episodes(
    pilot: ConditionData, detectable_difference_s: float, *, alpha: float = 0.05, power: float = 0.8
) -> dict[str, Any]:
    """Episodes per condition a study needs to detect a difference of ``detectable_difference_s`` in mean trial time.

    A paired t-test over episodes (statsmodels' ``TTestPower``, two-sided) with d_z = difference / SD, where SD is
    the pilot's between-episode SD of per-episode mean trial time. The study's SD of paired differences is
    unknown before it runs; the between-episode SD stands in for it, which is conservative as long as matched
    episodes correlate at ρ ≥ 0.5 (SD of differences = SD·sqrt(2(1 − ρ))), as episodes with the same seed do.
    """
    if not detectable_difference_s > 0:
        raise ValueError(f"detectable_difference_s must be a positive number of seconds, got {detectable_difference_s}")
    if not 0 < alpha < 1 or not 0 < power < 1:
        raise ValueError(f"alpha and power must lie in (0, 1), got alpha = {alpha}, power = {power}")
    if "trial_time_s" not in pilot.trials or "episode" not in pilot.trials:
        raise ValueError(f"the pilot {pilot.name!r} has no episode and trial_time_s columns")
    per_episode = pilot.trials.groupby("episode")["trial_time_s"].mean()
    if len(per_episode) < MIN_PILOT_EPISODES:
        raise ValueError(
            f"the pilot {pilot.name!r} has {len(per_episode)} episode(s); its between-episode SD needs at least "
            f"{MIN_PILOT_EPISODES}"
        )
    sd = float(per_episode.std(ddof=1))
    if not sd > 0:
        raise ValueError(f"the pilot {pilot.name!r}'s episodes all have the same mean trial time, so there is no SD")
    effect = detectable_difference_s / sd
    episodes = _paired_t_test_episodes(effect, alpha, power)
    sentence = (
        f"To detect a difference of {format_amount(detectable_difference_s * 1000, 'ms', '.0f')} in mean trial time "
        f"(paired t-test over episodes, α = {alpha:g}, power {power:g}), a study needs {episodes} episodes per "
        f"condition. This takes the SD of per-episode mean trial time over the pilot's {len(per_episode)} episodes "
        f"({format_amount(sd * 1000, 'ms', '.0f')}) as a conservative stand-in for the SD of the paired differences."
    )
    return {
        "episodes": episodes,
        "sd_s": sd,
        "effect_size_dz": effect,
        "detectable_difference_s": detectable_difference_s,
        "alpha": alpha,
        "power": power,
        "pilot_episodes": len(per_episode),
        "sentence": sentence,
    }


def _paired_t_test_episodes(effect: float, alpha: float, power: float) -> int:
    """The smallest number of episodes at which a two-sided paired t-test at ``alpha`` reaches ``power`` for d_z.

    The two-sided test's power is the chance the t statistic passes +t(α/2) plus the chance it falls below
    −t(α/2). For d_z > 0 the second term is below Φ(−t(α/2) − d_z·√n), under 1e-6 wherever the power is 0.5 or
    more, and scipy's noncentral t returns NaN for it once d_z·√n is large (a consistent pilot and a generous
    difference), which would leave ``solve_power`` without a root. So the power solved for is the first term
    alone: statsmodels' one-sided ("larger") power at α/2, which gives the two-sided sample size to within 1e-4
    of an episode where both can be evaluated.
    """
    solver = TTestPower()
    one_sided = {"effect_size": effect, "alpha": alpha / 2, "alternative": "larger"}
    if solver.power(nobs=MIN_STUDY_EPISODES, **one_sided) >= power:
        return MIN_STUDY_EPISODES  # solve_power finds no root below the smallest sample
    episodes = float(solver.solve_power(power=power, **one_sided))
    if not math.isfinite(episodes):
        raise ValueError(f"statsmodels found no sample size for d_z = {effect:.3g} at α = {alpha:g}, power {power:g}")
    return math.ceil(episodes)
