"""Analysis of pointing trials (paper §4.2): Fitts' law, ISO 9241-9 throughput, projected trajectories, minimum jerk.

Data model. The evaluation produces one :class:`TrialTable` (column arrays, one row per trial) and one
:class:`Trajectory` per trial. Positions are world-frame and in metres. The functions below are pure and take plain
arrays, so they work on a table's columns or on any other source; nothing here imports the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int_]
BoolArray = npt.NDArray[np.bool_]

EFFECTIVE_WIDTH_FACTOR = 4.133
"""We = 4.133·SD (ISO 9241-9): ≈ sqrt(2πe), the uniform width with the entropy of a normal endpoint spread."""

_TIME_TOLERANCE = 1e-9
"""Fraction of a resampling step by which grid times may pass a trial's last sample (float rounding)."""


@dataclass(frozen=True)
class TrialTable:
    """All trials of an evaluation, one row per trial; every array has length n (``(n, 3)`` for positions)."""

    episode: IntArray
    trial: IntArray
    """Index of the trial within its episode."""
    start_position_m: FloatArray
    """Fingertip at the trial's start, ``(n, 3)``."""
    target_position_m: FloatArray
    """Target centre, ``(n, 3)``."""
    distance_m: FloatArray
    """Fingertip at the trial's start to the target centre (Fitts' D)."""
    width_m: FloatArray
    """Target diameter (Fitts' W)."""
    movement_time_s: FloatArray
    hit: BoolArray
    endpoint_m: FloatArray | None = None
    """Fingertip at the end of the trial, ``(n, 3)``; ISO trials only, for the effective width."""

    def __post_init__(self) -> None:
        n = len(self.episode)
        columns = [self.trial, self.distance_m, self.width_m, self.movement_time_s, self.hit]
        points = [self.start_position_m, self.target_position_m]
        if self.endpoint_m is not None:
            points.append(self.endpoint_m)
        if any(np.shape(c) != (n,) for c in columns) or any(np.shape(p) != (n, 3) for p in points):
            raise ValueError(f"every TrialTable column needs {n} rows, positions shape ({n}, 3)")

    def __len__(self) -> int:
        return len(self.episode)


@dataclass(frozen=True)
class Trajectory:
    """One trial's fingertip samples, ``T`` of them."""

    time_s: FloatArray
    fingertip_position_m: FloatArray
    """``(T, 3)``."""
    fingertip_velocity_m_per_s: FloatArray
    """``(T, 3)``."""


def shannon_id_bits(distance_m: npt.ArrayLike, width_m: npt.ArrayLike) -> FloatArray:
    """Index of difficulty, Shannon formulation: ID = log2(D / W + 1), W the target diameter."""
    return np.log2(np.asarray(distance_m, dtype=float) / np.asarray(width_m, dtype=float) + 1.0)


@dataclass(frozen=True)
class FittsFit:
    """Fitts' law MT = a + b·ID fitted to group means; groups ordered by (distance bin, width bin)."""

    a_s: float
    b_s_per_bit: float
    r_squared: float
    """Of the group means; NaN when all group means have the same MT."""
    n_groups: int
    n_trials: int
    """Hit trials used."""
    group_id_bits: FloatArray
    group_mt_s: FloatArray


def fit_fitts(
    distance_m: npt.ArrayLike,
    width_m: npt.ArrayLike,
    movement_time_s: npt.ArrayLike,
    hit: npt.ArrayLike,
    n_bins: int = 5,
) -> FittsFit:
    """Fit Fitts' law the paper's way (§4.2.2): a line through group means of hit trials.

    ID = log2(D / W + 1). The hit trials are split into ``n_bins`` quantile bins of D and, independently, of W (edges
    from ``np.quantile`` over the hit trials; each trial falls in exactly one bin). Each non-empty cell of the
    ``n_bins × n_bins`` grid is a group with its mean ID and mean MT. a and b are the least-squares line through the
    groups' points, b = cov(ID, MT) / var(ID) and a = mean(MT) − b·mean(ID), and
    R² = 1 − Σ(MT_g − a − b·ID_g)² / Σ(MT_g − mean MT_g)² over the groups g.
    """
    distance = np.asarray(distance_m, dtype=float)
    width = np.asarray(width_m, dtype=float)
    movement_time = np.asarray(movement_time_s, dtype=float)
    is_hit = np.asarray(hit, dtype=bool)
    if distance.ndim != 1 or not (distance.shape == width.shape == movement_time.shape == is_hit.shape):
        raise ValueError("distance_m, width_m, movement_time_s and hit must be 1-D arrays of the same length")
    if n_bins < 1:
        raise ValueError(f"n_bins must be >= 1, got {n_bins}")
    distance, width, movement_time = distance[is_hit], width[is_hit], movement_time[is_hit]
    if distance.size < 2:
        raise ValueError(f"Fitts regression needs at least 2 hit trials, got {distance.size}")
    if np.any(width <= 0):
        raise ValueError("target widths must be positive")

    group = _quantile_bin(distance, n_bins) * n_bins + _quantile_bin(width, n_bins)
    _, member_of, counts = np.unique(group, return_inverse=True, return_counts=True)
    if counts.size < 2:
        raise ValueError(f"Fitts regression needs at least 2 non-empty groups, got {counts.size}")
    group_id = np.bincount(member_of, weights=shannon_id_bits(distance, width)) / counts
    group_mt = np.bincount(member_of, weights=movement_time) / counts
    id_spread = group_id - group_id.mean()
    if not np.any(id_spread):
        raise ValueError("all groups have the same mean ID, so the slope is undefined")

    mt_spread = group_mt - group_mt.mean()
    b = float(id_spread @ mt_spread / (id_spread @ id_spread))
    a = float(group_mt.mean() - b * group_id.mean())
    residual = group_mt - (a + b * group_id)
    total = float(mt_spread @ mt_spread)
    r_squared = 1.0 - float(residual @ residual) / total if total > 0 else math.nan
    return FittsFit(a, b, r_squared, int(counts.size), int(distance.size), group_id, group_mt)


def _quantile_bin(values: FloatArray, n_bins: int) -> IntArray:
    """Bin index 0..n_bins-1 of each value, edges at the values' quantiles."""
    edges = np.quantile(values, np.linspace(0.0, 1.0, n_bins + 1))
    # Searching the interior edges only puts the minimum in bin 0 and the maximum in the last bin.
    return np.searchsorted(edges[1:-1], values, side="right")


@dataclass(frozen=True)
class Throughput:
    """ISO 9241-9 effective throughput; per-sequence arrays are ordered like ``sequence_ids``."""

    throughput_bits_per_s: float
    """Mean of the per-sequence throughputs."""
    per_sequence_bits_per_s: FloatArray
    effective_width_m: FloatArray
    effective_amplitude_m: FloatArray
    effective_id_bits: FloatArray
    error_rate: float
    """Fraction of all trials that missed."""
    sequence_ids: IntArray


def effective_throughput(
    previous_target_m: npt.ArrayLike,
    target_m: npt.ArrayLike,
    endpoint_m: npt.ArrayLike,
    movement_time_s: npt.ArrayLike,
    hit: npt.ArrayLike,
    sequence: npt.ArrayLike,
) -> Throughput:
    """ISO 9241-9 effective throughput, the "mean of means" over sequences (Soukoreff & MacKenzie 2004).

    For trial i with previous target centre p_i (where the movement was meant to start; for a sequence's first
    trial pass the fingertip's start), target centre c_i and endpoint e_i, the task axis is
    u_i = (c_i − p_i) / ‖c_i − p_i‖ and::

        D_i  = ‖c_i − p_i‖              nominal amplitude
        dx_i = (e_i − c_i) · u_i         endpoint deviation along the axis; > 0 is an overshoot

    For each sequence s (an episode of ISO trials; hits and misses alike, since We is meant to absorb the errors)::

        Ae_s  = mean(D_i + dx_i)
        We_s  = 4.133 · SD(dx_i)          sample SD (ddof = 1)
        IDe_s = log2(Ae_s / We_s + 1)
        TP_s  = IDe_s / mean(MT_i)

    Throughput = mean over sequences of TP_s; error rate = misses / all trials. Arrays: positions ``(n, 3)``,
    the rest ``(n,)``; ``sequence`` holds any integer id per trial.
    """
    previous = np.asarray(previous_target_m, dtype=float)
    target = np.asarray(target_m, dtype=float)
    endpoint = np.asarray(endpoint_m, dtype=float)
    movement_time = np.asarray(movement_time_s, dtype=float)
    is_hit = np.asarray(hit, dtype=bool)
    sequence_id = np.asarray(sequence)
    n = movement_time.size
    if any(x.shape != (n,) for x in (movement_time, is_hit, sequence_id)) or any(
        x.shape != (n, 3) for x in (previous, target, endpoint)
    ):
        raise ValueError("positions must be (n, 3) and movement_time_s, hit, sequence (n,) for the same n")
    if n == 0:
        raise ValueError("no trials to compute a throughput from")

    axis = target - previous
    amplitude = np.linalg.norm(axis, axis=1)
    if np.any(amplitude <= 0):
        raise ValueError("a trial's previous target coincides with its target, so it has no task axis")
    deviation = np.einsum("ij,ij->i", endpoint - target, axis / amplitude[:, None])

    ids, member_of, counts = np.unique(sequence_id, return_inverse=True, return_counts=True)
    if np.any(counts < 2):
        raise ValueError(f"every sequence needs at least 2 trials for an endpoint SD; sequence sizes {counts.tolist()}")
    widths, amplitudes, id_bits, per_sequence = [], [], [], []
    for s in range(ids.size):
        member = member_of == s
        spread = float(np.std(deviation[member], ddof=1))
        if spread == 0:
            raise ValueError(f"sequence {ids[s]} has no endpoint spread along the task axis, so We = 0")
        width = EFFECTIVE_WIDTH_FACTOR * spread
        effective_amplitude = float(np.mean(amplitude[member] + deviation[member]))
        effective_id = math.log2(effective_amplitude / width + 1.0)
        widths.append(width)
        amplitudes.append(effective_amplitude)
        id_bits.append(effective_id)
        per_sequence.append(effective_id / float(np.mean(movement_time[member])))
    return Throughput(
        throughput_bits_per_s=float(np.mean(per_sequence)),
        per_sequence_bits_per_s=np.array(per_sequence),
        effective_width_m=np.array(widths),
        effective_amplitude_m=np.array(amplitudes),
        effective_id_bits=np.array(id_bits),
        error_rate=float(np.mean(~is_hit)),
        sequence_ids=ids,
    )


def previous_target_positions(trials: TrialTable) -> FloatArray:
    """Per trial, the target centre of the episode's previous trial; the fingertip start for an episode's first."""
    previous = np.array(trials.start_position_m, dtype=float)
    for episode in np.unique(trials.episode):
        rows = np.flatnonzero(trials.episode == episode)
        rows = rows[np.argsort(trials.trial[rows], kind="stable")]
        previous[rows[1:]] = trials.target_position_m[rows[:-1]]
    return previous


@dataclass(frozen=True)
class ProjectedTrajectory:
    """A trajectory projected onto its start→target line, in fractions of the distance D."""

    time_s: FloatArray
    """Since the trial's first sample."""
    position: FloatArray
    """0 at the start, 1 at the target centre; > 1 is an overshoot."""
    velocity_per_s: FloatArray
    distance_m: float


def project_trajectory(trajectory: Trajectory, start_m: npt.ArrayLike, target_m: npt.ArrayLike) -> ProjectedTrajectory:
    """Project onto the direct path (paper Fig. 5): with u = (c − s)/D, D = ‖c − s‖, s the start, c the target centre,

    position(t) = (x(t) − s)·u / D and velocity(t) = v(t)·u / D, in 1/s.
    """
    start = np.asarray(start_m, dtype=float)
    path = np.asarray(target_m, dtype=float) - start
    distance = float(np.linalg.norm(path))
    if distance <= 0:
        raise ValueError("start and target coincide, so there is no direction to project on")
    scaled_axis = path / distance**2
    time = np.asarray(trajectory.time_s, dtype=float)
    return ProjectedTrajectory(
        time_s=time - time[0],
        position=(np.asarray(trajectory.fingertip_position_m) - start) @ scaled_axis,
        velocity_per_s=np.asarray(trajectory.fingertip_velocity_m_per_s) @ scaled_axis,
        distance_m=distance,
    )


@dataclass(frozen=True)
class WidthGroupProjection:
    """Mean projected trajectory of the trials in one target-width bin."""

    width_min_m: float
    width_max_m: float
    mean_width_m: float
    n_trials: int
    time_s: FloatArray
    position: FloatArray
    velocity_per_s: FloatArray
    n_running: IntArray
    """Trials still running at each grid time, i.e. averaged there."""


def mean_projection_by_width(
    projections: Sequence[ProjectedTrajectory],
    width_m: npt.ArrayLike,
    n_bins: int = 3,
    time_step_s: float = 0.01,
) -> list[WidthGroupProjection]:
    """Average projected trajectories per target-width bin, on an absolute time grid (paper Fig. 5).

    If there are at most ``n_bins`` distinct widths, each is its own group (the paper's Fig. 5 uses fixed sizes);
    otherwise widths are split into ``n_bins`` quantile bins, empty ones skipped. Each trial is resampled with
    ``np.interp`` on the grid 0, Δt, 2Δt, … up to the bin's longest trial. At each grid time the mean runs over the
    trials still running then, so a mean never mixes in finished trials held at their last sample; ``n_running``
    says how many were averaged. Absolute rather than normalised time keeps the effect of width on duration visible.
    """
    widths = np.asarray(width_m, dtype=float)
    if widths.shape != (len(projections),):
        raise ValueError(f"need one width per projection, got {widths.shape} for {len(projections)}")
    if not projections:
        raise ValueError("no projected trajectories to average")
    if time_step_s <= 0 or n_bins < 1:
        raise ValueError(f"need time_step_s > 0 and n_bins >= 1, got {time_step_s} and {n_bins}")
    tolerance_s = _TIME_TOLERANCE * time_step_s
    distinct, distinct_index = np.unique(widths, return_inverse=True)
    bins = distinct_index if distinct.size <= n_bins else _quantile_bin(widths, n_bins)
    groups = []
    for b in np.unique(bins):
        members = [projections[int(i)] for i in np.flatnonzero(bins == b)]
        durations = np.array([p.time_s[-1] for p in members])
        grid = np.arange(math.floor(durations.max() / time_step_s + _TIME_TOLERANCE) + 1) * time_step_s
        position = np.full((len(members), grid.size), np.nan)
        velocity = np.full_like(position, np.nan)
        for row, p in enumerate(members):
            running = grid <= p.time_s[-1] + tolerance_s
            position[row, running] = np.interp(grid[running], p.time_s, p.position)
            velocity[row, running] = np.interp(grid[running], p.time_s, p.velocity_per_s)
        in_bin = widths[bins == b]
        groups.append(
            WidthGroupProjection(
                width_min_m=float(in_bin.min()),
                width_max_m=float(in_bin.max()),
                mean_width_m=float(in_bin.mean()),
                n_trials=len(members),
                time_s=grid,
                position=np.nanmean(position, axis=0),
                velocity_per_s=np.nanmean(velocity, axis=0),
                n_running=np.sum(~np.isnan(position), axis=0),
            )
        )
    return groups


@dataclass(frozen=True)
class PeakVelocity:
    """The speed of the movement itself in one target-width bin (paper Fig. 5: smaller targets, slower movements)."""

    width_min_m: float
    width_max_m: float
    n_trials: int
    mean_peak_velocity_per_s: float
    """Mean over the trials of each one's peak projected velocity (in distances D a second)."""
    mean_time_to_peak_s: float
    """Mean over the trials of the time from the target's appearance to that peak."""


def peak_velocity_by_width(
    projections: Sequence[ProjectedTrajectory], width_m: npt.ArrayLike, n_bins: int = 3
) -> list[PeakVelocity]:
    """Each trial's peak projected velocity and its time, averaged per width bin, widest bin first (the bins of
    `mean_projection_by_width`: distinct widths if there are at most ``n_bins``, else quantile bins)."""
    widths = np.asarray(width_m, dtype=float)
    if widths.shape != (len(projections),) or not projections:
        raise ValueError(f"need one width per projection and at least one, got {widths.shape}")
    peaks = np.array([float(np.max(p.velocity_per_s)) for p in projections])
    times = np.array([float(p.time_s[int(np.argmax(p.velocity_per_s))]) for p in projections])
    distinct, distinct_index = np.unique(widths, return_inverse=True)
    bins = distinct_index if distinct.size <= n_bins else _quantile_bin(widths, n_bins)
    groups = [
        PeakVelocity(
            width_min_m=float(widths[bins == b].min()),
            width_max_m=float(widths[bins == b].max()),
            n_trials=int(np.sum(bins == b)),
            mean_peak_velocity_per_s=float(peaks[bins == b].mean()),
            mean_time_to_peak_s=float(times[bins == b].mean()),
        )
        for b in np.unique(bins)
    ]
    return sorted(groups, key=lambda group: -group.width_max_m)


def minimum_jerk(
    time_s: npt.ArrayLike, duration_s: float, start: npt.ArrayLike, end: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Minimum-jerk position and velocity from rest at ``start`` to rest at ``end`` (Flash & Hogan 1985).

    With τ = t / T clipped to [0, 1]::

        x(t) = x0 + (x1 − x0)(10τ³ − 15τ⁴ + 6τ⁵)
        v(t) = (x1 − x0) / T · (30τ² − 60τ³ + 30τ⁴)

    ``start`` and ``end`` may be scalars (projected positions) or points; the result has shape ``(T,) + start.shape``.
    """
    if duration_s <= 0:
        raise ValueError(f"duration_s must be positive, got {duration_s}")
    x0 = np.asarray(start, dtype=float)
    delta = np.asarray(end, dtype=float) - x0
    tau = np.clip(np.asarray(time_s, dtype=float) / duration_s, 0.0, 1.0)
    shape = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    rate = 30.0 * tau**2 * (1.0 - tau) ** 2 / duration_s
    return x0 + np.multiply.outer(shape, delta), np.multiply.outer(rate, delta)


@dataclass(frozen=True)
class MinimumJerkComparison:
    """A projected trajectory next to the minimum-jerk profile with the same duration and end points."""

    time_s: FloatArray
    position: FloatArray
    velocity_per_s: FloatArray
    min_jerk_position: FloatArray
    min_jerk_velocity_per_s: FloatArray
    duration_s: float
    position_rmse: float
    """In fractions of the distance D."""
    velocity_rmse_per_s: float


def first_entry_index(trajectory: Trajectory, target_m: npt.ArrayLike, target_radius_m: float) -> int | None:
    """Index of the first sample with the fingertip inside the target sphere, or None if it never enters."""
    distance = np.linalg.norm(np.asarray(trajectory.fingertip_position_m) - np.asarray(target_m), axis=1)
    inside = np.flatnonzero(distance <= target_radius_m)
    return int(inside[0]) if inside.size else None


def compare_minimum_jerk(projection: ProjectedTrajectory, end_index: int | None = None) -> MinimumJerkComparison:
    """RMSE between a projected trajectory and its minimum-jerk profile.

    The segment runs from the trial's first sample to ``end_index`` (inclusive; default the last sample). For the
    paper's surge phase (Fig. 6) pass ``first_entry_index(...)``. The profile uses the segment's duration and its
    observed first and last projected positions: at first entry the fingertip is on the target's surface, not at
    its centre, and MinJerk needs the end points given. RMSE = sqrt(mean((observed − profile)²)) over the samples.
    """
    last = projection.time_s.size - 1 if end_index is None else end_index
    if not 1 <= last < projection.time_s.size:
        raise ValueError(f"end_index must select at least 2 samples of {projection.time_s.size}, got {end_index}")
    time = projection.time_s[: last + 1]
    position = projection.position[: last + 1]
    velocity = projection.velocity_per_s[: last + 1]
    duration = float(time[-1] - time[0])
    profile_position, profile_velocity = minimum_jerk(time - time[0], duration, position[0], position[-1])
    return MinimumJerkComparison(
        time_s=time,
        position=position,
        velocity_per_s=velocity,
        min_jerk_position=profile_position,
        min_jerk_velocity_per_s=profile_velocity,
        duration_s=duration,
        position_rmse=float(np.sqrt(np.mean((position - profile_position) ** 2))),
        velocity_rmse_per_s=float(np.sqrt(np.mean((velocity - profile_velocity) ** 2))),
    )


def joint_angle_spread(angles_rad: npt.ArrayLike, names: Sequence[str]) -> dict[str, dict[str, float]]:
    """5th percentile, median and 95th percentile of each joint's angle, in degrees.

    Shows which postures a user works in: a user whose elbow flexion spans only its limit (0°) reaches with
    the elbow locked straight.
    """
    degrees = np.degrees(np.asarray(angles_rad, dtype=float))
    if degrees.ndim != 2 or degrees.shape[1] != len(names) or degrees.shape[0] == 0:
        raise ValueError(f"need a (steps, {len(names)}) array of joint angles, got shape {degrees.shape}")
    low, median, high = np.percentile(degrees, [5, 50, 95], axis=0)
    return {
        name: {"p5": float(low[i]), "median": float(median[i]), "p95": float(high[i])} for i, name in enumerate(names)
    }


RADIUS_BANDS_M = ((0.0, 0.02), (0.02, 0.05), (0.05, 0.10), (0.10, math.inf))
"""Target-radius bands of the per-band table: real keys and buttons (under 2 cm), small targets, and the
paper's range in two halves."""


def _band_label(low: float, high: float) -> str:
    if low == 0:
        return f"under {high * 100:g} cm"
    return f"{low * 100:g} cm and over" if math.isinf(high) else f"{low * 100:g}-{high * 100:g} cm"


def radius_band_table(
    radius_m: npt.ArrayLike,
    hit: npt.ArrayLike,
    movement_time_s: npt.ArrayLike,
    trial_time_s: npt.ArrayLike,
    overshoot_m: npt.ArrayLike,
    dwell_speed_m_per_s: npt.ArrayLike,
) -> list[dict[str, Any]]:
    """Per target-radius band (`RADIUS_BANDS_M`) with trials: their count, success rate, mean movement time of the
    hits, mean trial time, the hits' mean overshoot (how far past the target's centre, along the path, the
    fingertip went; NaN where a hit has none measured, as the first of an episode) and the hits' mean fingertip
    speed while they dwelt inside the target (how steadily the hand holds; NaN for a miss)."""
    radius, hits = np.asarray(radius_m, float), np.asarray(hit, bool)
    movement, trial, overshoot, dwell_speed = (
        np.asarray(values, float) for values in (movement_time_s, trial_time_s, overshoot_m, dwell_speed_m_per_s)
    )
    table = []
    for low, high in RADIUS_BANDS_M:
        inside = (radius >= low) & (radius < high)
        if not inside.any():
            continue
        hit_here = inside & hits
        measured = hit_here & ~np.isnan(overshoot)
        table.append({
            "band": _band_label(low, high),
            "radius_min_m": low,
            "radius_max_m": None if math.isinf(high) else high,
            "trials": int(inside.sum()),
            "success_rate": float(hit_here.sum() / inside.sum()),
            "mean_movement_time_s": float(movement[hit_here].mean()) if hit_here.any() else None,
            "mean_trial_time_s": float(trial[inside].mean()),
            "mean_overshoot_m": float(overshoot[measured].mean()) if measured.any() else None,
            "mean_dwell_speed_m_per_s": float(dwell_speed[hit_here].mean()) if hit_here.any() else None,
        })  # fmt: skip
    return table
