"""The replay's logic without Viser or MuJoCo: stored trajectories, timeline segments, playback, colours.

A *segment* is what the timeline scrubs through: one episode (all its trials) or one trial of it.
Positions on the timeline are seconds since the segment's first frame.
"""

from __future__ import annotations

import csv
import html
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Playback speeds offered, as multiples of real time.
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)
#: Colour of a muscle at rest and fully activated; activations in between are blended linearly.
RESTING_MUSCLE_RGB = (70, 110, 190)
ACTIVE_MUSCLE_RGB = (230, 40, 30)
_TIME_SLACK_S = 1e-6
_ARRAYS = ("episode", "trial", "time_s", "qpos", "fingertip_m", "activation", "target_m", "target_radius_m")


class ReplayDataError(ValueError):
    """The stored results cannot be replayed; the message says what is wrong in one line."""


@dataclass(frozen=True)
class Trajectories:
    """``trajectories.npz`` of an evaluation (see `sim.evaluation`): one row per control step."""

    episode: np.ndarray
    trial: np.ndarray
    time_s: np.ndarray
    """Seconds since the start of the step's episode; non-decreasing within an episode."""
    qpos: np.ndarray
    fingertip_m: np.ndarray
    activation: np.ndarray
    target_m: np.ndarray
    target_radius_m: np.ndarray
    muscle_names: tuple[str, ...]

    @classmethod
    def load(cls, path: Path) -> Trajectories:
        """Read ``path``; raises `ReplayDataError` when arrays are missing or of unequal length."""
        try:
            with np.load(path) as stored:
                missing = [name for name in (*_ARRAYS, "muscle_names") if name not in stored.files]
                if missing:
                    raise ReplayDataError(f"{path.name} lacks {', '.join(missing)}")
                arrays = {name: stored[name] for name in _ARRAYS}
                muscle_names = tuple(str(name) for name in stored["muscle_names"])
        except (OSError, ValueError) as error:
            if isinstance(error, ReplayDataError):
                raise
            raise ReplayDataError(f"cannot read {path.name}: {error}") from error
        lengths = {name: len(array) for name, array in arrays.items()}
        if len(set(lengths.values())) != 1 or not lengths["episode"]:
            raise ReplayDataError(f"{path.name} holds no steps or arrays of unequal length: {lengths}")
        if arrays["activation"].shape[1] != len(muscle_names):
            raise ReplayDataError(f"{path.name} has {arrays['activation'].shape[1]} activations per step but "
                                  f"{len(muscle_names)} muscle names")  # fmt: skip
        return cls(**arrays, muscle_names=muscle_names)

    def __len__(self) -> int:
        return len(self.episode)


@dataclass(frozen=True)
class TrialOutcome:
    """One row of ``trials.csv``, as far as the replay shows it."""

    hit: bool
    movement_time_s: float


def load_outcomes(path: Path) -> dict[tuple[int, int], TrialOutcome]:
    """``trials.csv`` by (episode, trial); empty when the file is missing."""
    if not path.is_file():
        return {}
    with path.open(newline="") as file:
        return {
            (int(row["episode"]), int(row["trial"])): TrialOutcome(
                hit=row["hit"] == "1", movement_time_s=float(row["movement_time_s"])
            )
            for row in csv.DictReader(file)
        }


@dataclass(frozen=True)
class Segment:
    """A contiguous run of frames ``[start, stop)``: an episode, or one trial when ``trial`` is set."""

    episode: int
    trial: int | None
    start: int
    stop: int
    start_time_s: float
    duration_s: float


class Timeline:
    """Finds episodes, trials and the frame shown at a time, from the per-step episode, trial and time arrays."""

    def __init__(self, episode: np.ndarray, trial: np.ndarray, time_s: np.ndarray):
        self._episode = np.asarray(episode)
        self._trial = np.asarray(trial)
        self._time_s = np.asarray(time_s, dtype=np.float64)

    def episodes(self) -> list[int]:
        return [int(value) for value in np.unique(self._episode)]

    def trials(self, episode: int) -> list[int]:
        return [int(value) for value in np.unique(self._trial[self._episode == episode])]

    def segment(self, episode: int, trial: int | None = None) -> Segment:
        """The frames of ``episode``, or of its ``trial``; raises `ReplayDataError` for an unknown one."""
        mask = self._episode == episode
        if trial is not None:
            mask &= self._trial == trial
        frames = np.flatnonzero(mask)
        what = f"episode {episode}" + ("" if trial is None else f" trial {trial}")
        if not len(frames):
            raise ReplayDataError(f"no {what} in the trajectories")
        start, stop = int(frames[0]), int(frames[-1]) + 1
        if stop - start != len(frames):
            raise ReplayDataError(f"the frames of {what} are not contiguous")
        start_time = float(self._time_s[start])
        return Segment(episode, trial, start, stop, start_time, float(self._time_s[stop - 1]) - start_time)

    def frame_at(self, segment: Segment, position_s: float) -> int:
        """The last frame of ``segment`` whose time is at most ``position_s`` into it (clamped to the segment)."""
        times = self._time_s[segment.start : segment.stop]
        # A little slack, so that `position_of` a frame leads back to that frame despite rounding.
        offset = int(np.searchsorted(times, segment.start_time_s + position_s + _TIME_SLACK_S, side="right")) - 1
        return segment.start + min(max(offset, 0), segment.stop - segment.start - 1)

    def neighbour(self, segment: Segment, frame: int, direction: int) -> int:
        """The frame of ``segment`` shown just after (``direction`` > 0) or before ``frame``, skipping frames
        of the same time (a trial's first frame shares its time with the previous trial's last)."""
        times = self._time_s[segment.start : segment.stop]
        time_s = self._time_s[frame]
        if direction > 0:
            index = int(np.searchsorted(times, time_s + _TIME_SLACK_S, side="right"))
            return self.frame_at(segment, float(times[min(index, len(times) - 1)]) - segment.start_time_s)
        index = int(np.searchsorted(times, time_s - _TIME_SLACK_S, side="left")) - 1
        return segment.start + max(index, 0)

    def position_of(self, segment: Segment, frame: int) -> float:
        """Seconds from the start of ``segment`` to ``frame``."""
        return float(self._time_s[frame]) - segment.start_time_s

    def trial_of(self, frame: int) -> int:
        return int(self._trial[frame])


@dataclass
class Playback:
    """A play head over a segment of ``duration_s``, advanced by wall-clock time times the speed."""

    duration_s: float
    position_s: float = 0.0
    speed: float = 1.0
    playing: bool = False
    loop: bool = True
    """At the end: start again (True) or stop there (False)."""

    def advance(self, wall_s: float) -> None:
        """Move the play head by ``wall_s`` seconds of wall-clock time, if playing."""
        if not self.playing:
            return
        position = self.position_s + wall_s * self.speed
        if position <= self.duration_s:
            self.position_s = position
        elif self.loop and self.duration_s > 0:
            self.position_s = position % self.duration_s
        else:
            self.position_s, self.playing = self.duration_s, False

    def seek(self, position_s: float) -> None:
        self.position_s = min(max(position_s, 0.0), self.duration_s)

    def set_speed(self, speed: float) -> None:
        if not SPEEDS[0] <= speed <= SPEEDS[-1]:
            raise ValueError(f"speed must be between {SPEEDS[0]:g} and {SPEEDS[-1]:g}, got {speed:g}")
        self.speed = speed

    def toggle(self) -> None:
        """Play or pause; playing from the end of a segment that does not loop starts it again."""
        if not self.playing and self.position_s >= self.duration_s:
            self.position_s = 0.0
        self.playing = not self.playing


def speed_label(speed: float) -> str:
    return f"{speed:g}×"


def activation_colours(activation: np.ndarray) -> np.ndarray:
    """RGB (uint8, shape ``(..., 3)``) for activations in [0, 1] (values outside are clipped)."""
    level = np.clip(np.asarray(activation, dtype=np.float64), 0.0, 1.0)[..., None]
    blended = (1.0 - level) * np.array(RESTING_MUSCLE_RGB) + level * np.array(ACTIVE_MUSCLE_RGB)
    return np.rint(blended).astype(np.uint8)


def activation_bars_html(names: tuple[str, ...], activation: np.ndarray) -> str:
    """One labelled bar per muscle, as long as its activation and in its colour."""
    rows = []
    for name, level, (red, green, blue) in zip(names, activation, activation_colours(activation), strict=True):
        percent = 100.0 * min(max(float(level), 0.0), 1.0)
        rows.append(
            '<div style="display:flex;align-items:center;gap:6px;font-size:0.8em;line-height:1.5">'
            f'<span style="width:5.5em;font-family:monospace">{html.escape(name)}</span>'
            '<span style="flex:1;background:#e8e8e8;height:0.7em">'
            f'<span style="display:block;height:100%;width:{percent:.0f}%;background:rgb({red},{green},{blue})">'
            "</span></span>"
            f'<span style="width:2.5em;text-align:right">{level:.2f}</span></div>'
        )
    return f'<div style="padding:0 0.5em">{"".join(rows)}</div>'


def polyline_segments(points: np.ndarray) -> np.ndarray:
    """The ``(N - 1, 2, 3)`` line segments joining ``N`` consecutive points."""
    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    return np.stack([points[:-1], points[1:]], axis=1)


@dataclass(frozen=True)
class Target:
    """The target of one trial."""

    trial: int
    position_m: np.ndarray
    radius_m: float


def segment_targets(trajectories: Trajectories, segment: Segment) -> list[Target]:
    """The target of every trial in ``segment``, as it was at the trial's first frame."""
    trials = trajectories.trial[segment.start : segment.stop]
    firsts = segment.start + np.flatnonzero(np.r_[True, trials[1:] != trials[:-1]])
    return [
        Target(
            int(trajectories.trial[i]),
            trajectories.target_m[i].astype(np.float64),
            float(trajectories.target_radius_m[i]),
        )
        for i in firsts
    ]


def is_inside(fingertip_m: np.ndarray, target_m: np.ndarray, radius_m: float) -> bool:
    return float(np.linalg.norm(np.asarray(fingertip_m) - np.asarray(target_m))) <= radius_m
