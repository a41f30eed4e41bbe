"""The replay in Viser: the model drawn by mjviser, overlays (paths, targets, muscles), the GUI and the play loop.

GUI callbacks run on Viser's threads (or on the thread that assigns an input's value) and only change the
playback state under a lock; the loop in `run`, on the main thread, draws (the eye camera's OpenGL context
lives there).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import viser
from mjviser import ViserMujocoScene

from frontend.viewer.pose import ReplayPose
from frontend.viewer.replay import (
    RESTING_MUSCLE_RGB,
    SPEEDS,
    Playback,
    ReplayDataError,
    Segment,
    Timeline,
    Trajectories,
    TrialOutcome,
    activation_bars_html,
    activation_colours,
    is_inside,
    load_outcomes,
    polyline_segments,
    segment_targets,
    speed_label,
)
from sim.results import MODEL, TRAJECTORIES, TRIALS

if TYPE_CHECKING:
    from sim.rendering import OffscreenRenderer

logger = logging.getLogger(__name__)

#: The scene is redrawn at most this often; the panel (slider, status, bars, eye image) less often.
FRAME_PERIOD_S = 1 / 30
PANEL_PERIOD_S = 0.1
#: Twice the policy's default eye resolution (`sim.scene.EyeConfig`), so that a person can make it out.
EYE_WIDTH_PX, EYE_HEIGHT_PX = 240, 160
ALL_TRIALS = "all"
PREVIOUS_FRAME, NEXT_FRAME = "◀ previous", "next ▶"
#: The element of the status line in the page, with ``data-episode``, ``data-trial`` and ``data-frame``.
STATUS_ELEMENT_ID = "simuser-replay-status"
#: Where the initial camera sits relative to the middle of the fingertip's and the targets' positions.
CAMERA_OFFSET_M = np.array([0.75, -0.85, 0.35])
PATH_RGB, TRIAL_PATH_RGB = (150, 150, 150), (255, 140, 0)
TARGET_RGB, TARGET_INSIDE_RGB, OTHER_TARGET_RGB = (40, 200, 60), (255, 200, 0), (120, 170, 120)
OTHER_TARGET_OPACITY = 0.2
PATH_THICKNESS_M, TRIAL_PATH_THICKNESS_M, MUSCLE_THICKNESS_M = 0.003, 0.005, 0.004


@dataclass(frozen=True)
class ReplayData:
    """What an evaluation's results folder holds for a replay."""

    model: mujoco.MjModel
    trajectories: Trajectories
    outcomes: dict[tuple[int, int], TrialOutcome]

    @classmethod
    def load(cls, results_dir: Path) -> ReplayData:
        """Read ``results_dir``; raises `ReplayDataError` when it cannot be replayed."""
        model_path = results_dir / MODEL
        if not model_path.is_file():
            raise ReplayDataError(f"{results_dir} has no {MODEL} (the compiled scene to draw)")
        if not (results_dir / TRAJECTORIES).is_file():
            raise ReplayDataError(f"{results_dir} has no {TRAJECTORIES}")
        try:
            model = mujoco.MjModel.from_binary_path(str(model_path))
        except Exception as error:  # MuJoCo reports a bad file with a plain Exception
            raise ReplayDataError(f"cannot load {MODEL}: {error}") from error
        trajectories = Trajectories.load(results_dir / TRAJECTORIES)
        if trajectories.qpos.shape[1] != model.nq:
            raise ReplayDataError(
                f"{TRAJECTORIES} holds {trajectories.qpos.shape[1]} qpos values per step, {MODEL} {model.nq}"
            )
        return cls(model, trajectories, load_outcomes(results_dir / TRIALS))


def _eye_renderer(model: mujoco.MjModel) -> OffscreenRenderer | None:
    """An offscreen renderer of the model's eye camera, or None when the scene has none or OpenGL is missing."""
    # sim's renderer draws the lean view the policy saw; imported here, since sim.perception brings gymnasium.
    from sim.perception import EYE_CAMERA, EYE_GEOM_GROUPS
    from sim.rendering import CameraView, OffscreenRenderer, RenderingUnavailable

    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, EYE_CAMERA) < 0:
        return None
    # The scene's offscreen buffer is as small as the policy's eye; the replay draws a larger image.
    offscreen = model.vis.global_
    offscreen.offwidth, offscreen.offheight = (
        max(offscreen.offwidth, EYE_WIDTH_PX),
        max(offscreen.offheight, EYE_HEIGHT_PX),
    )
    view = CameraView(EYE_CAMERA, EYE_WIDTH_PX, EYE_HEIGHT_PX, EYE_GEOM_GROUPS, rgb=True, depth=False)
    try:
        return OffscreenRenderer(model, view)
    except RenderingUnavailable as error:
        logger.warning("no eye camera view: %s", error)
        return None


class ReplayViewer:
    """One evaluation replayed on ``server``: build it, then call `run`.

    Its inputs (``episode_input``, ``trial_input``, ``play_button``, ...) are public: assigning one's value acts
    like a click in the browser.
    """

    def __init__(self, server: viser.ViserServer, data: ReplayData):
        self._server = server
        self._trajectories = data.trajectories
        self._outcomes = data.outcomes
        self._pose = ReplayPose(data.model, data.trajectories)
        self._timeline = Timeline(data.trajectories.episode, data.trajectories.trial, data.trajectories.time_s)
        self._lock = threading.RLock()
        self._sync = threading.local()
        self._segment = self._timeline.segment(self._timeline.episodes()[0])
        self._playback = Playback(self._segment.duration_s)
        self._segment_changed = True
        self._shown_frame = -1
        self._shown_trial: int | None = None
        self._target_nodes: list[viser.IcosphereHandle] = []
        self._last_panel_s = 0.0
        self._scene = self._build_scene(data.model)
        self._build_overlays()
        self._build_gui()
        self._eye: OffscreenRenderer | None = None
        self.draw()

    @property
    def shown_frame(self) -> int:
        """The index (into the trajectories) of the frame drawn last."""
        return self._shown_frame

    def add_eye_view(self) -> bool:
        """Show what the eye camera sees at the current frame (on the calling thread's OpenGL context); False
        when the scene has no eye or OpenGL is missing. Takes a second or two, so call it once clients may come."""
        self._eye = _eye_renderer(self._pose.model)
        if self._eye is None:
            return False
        with self._replay_tab:
            self._eye_image = self._server.gui.add_image(
                np.zeros((EYE_HEIGHT_PX, EYE_WIDTH_PX, 3), dtype=np.uint8),
                label="Eye camera",
                format="jpeg",
                jpeg_quality=85,
            )
        self._shown_frame = -1  # draw the frame and the panel, now with the eye's image, again
        return True

    # -- building -----------------------------------------------------------------------------
    def _build_scene(self, model: mujoco.MjModel) -> ViserMujocoScene:
        target = self._pose.target_geom
        # mjviser bakes a geom's size into its mesh; the replay draws the target itself so that its radius can
        # follow the trials. The model keeps the geom for the eye camera.
        saved_rgba = None if target is None else model.geom_rgba[target].copy()
        if target is not None:
            model.geom_rgba[target, 3] = 0.0
        scene = ViserMujocoScene(self._server, model, num_envs=1)
        if saved_rgba is not None:
            model.geom_rgba[target] = saved_rgba
        # A fixed world frame, so that the overlays drawn in world coordinates stay on the model.
        scene.camera_tracking_enabled = False
        t = self._trajectories
        look_at = (t.fingertip_m.mean(axis=0) + t.target_m.mean(axis=0)) / 2
        self._server.initial_camera.look_at = look_at
        self._server.initial_camera.position = look_at + CAMERA_OFFSET_M
        self._server.initial_camera.up = (0.0, 0.0, 1.0)
        return scene

    def _build_overlays(self) -> None:
        scene = self._server.scene
        empty = np.zeros((0, 2, 3), dtype=np.float32)
        self._path = scene.add_line_segments("/replay/path", empty, PATH_RGB, thickness=PATH_THICKNESS_M)
        self._trial_path = scene.add_line_segments(
            "/replay/trial_path", empty, TRIAL_PATH_RGB, thickness=TRIAL_PATH_THICKNESS_M
        )
        self._target = scene.add_icosphere("/replay/target", radius=0.05, color=TARGET_RGB, cast_shadow=False)
        self._target.visible = self._pose.target_geom is not None
        self._muscles = scene.add_line_segments(
            "/replay/muscles", empty, RESTING_MUSCLE_RGB, thickness=MUSCLE_THICKNESS_M
        )

    def _build_gui(self) -> None:
        gui = self._server.gui
        tabs = gui.add_tab_group()
        self._replay_tab = tabs.add_tab("Replay", icon=viser.Icon.PLAYER_PLAY)
        with self._replay_tab:
            self.status = gui.add_html("")
            episodes = [str(e) for e in self._timeline.episodes()]
            self.episode_input = gui.add_dropdown("Episode", episodes, initial_value=episodes[0])
            self.trial_input = gui.add_dropdown("Trial", self._trial_options(int(episodes[0])))
            self.play_button = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.step_buttons = gui.add_button_group("Frame", [PREVIOUS_FRAME, NEXT_FRAME])
            self.speed_input = gui.add_dropdown(
                "Speed", [speed_label(s) for s in SPEEDS], initial_value=speed_label(1.0)
            )
            self.loop_input = gui.add_checkbox("Loop", initial_value=True)
            self.time_input = gui.add_slider(
                "Time (s)", min=0.0, max=self._slider_max(), step=self._time_step_s(), initial_value=0.0
            )
        with tabs.add_tab("Muscles", icon=viser.Icon.ACTIVITY):
            gui.add_markdown("Activation of each muscle (0 to 1); the muscles' paths in the scene share the colours.")
            self._bars = gui.add_html("")

        self.episode_input.on_update(self._on_episode)
        self.trial_input.on_update(self._on_trial)
        self.play_button.on_click(self._on_play)
        self.step_buttons.on_click(self._on_step)
        self.speed_input.on_update(self._on_speed)
        self.loop_input.on_update(self._on_loop)
        self.time_input.on_update(self._on_time)

    def _trial_options(self, episode: int) -> list[str]:
        return [ALL_TRIALS, *(str(trial) for trial in self._timeline.trials(episode))]

    def _time_step_s(self) -> float:
        steps = np.diff(self._trajectories.time_s[self._segment.start : self._segment.stop])
        positive = steps[steps > 0]
        return float(np.median(positive)) if len(positive) else 0.01

    def _slider_max(self) -> float:
        return max(self._segment.duration_s, self._time_step_s())

    # -- GUI callbacks (Viser threads, or the thread assigning a value) ----------------------------
    @contextlib.contextmanager
    def _syncing(self) -> Iterator[None]:
        """Within: values this thread assigns to inputs show the state and are no requests to change it."""
        self._sync.active = True
        try:
            yield
        finally:
            self._sync.active = False

    def _is_syncing(self) -> bool:
        return bool(getattr(self._sync, "active", False))

    def _select(self, segment: Segment) -> None:
        with self._lock:
            self._segment = segment
            self._playback.duration_s = segment.duration_s
            self._playback.seek(0.0)
            self._segment_changed = True

    def _on_episode(self, _event: viser.GuiEvent[Any]) -> None:
        episode = int(self.episode_input.value)
        self._select(self._timeline.segment(episode))
        with self._syncing():
            self.trial_input.options = self._trial_options(episode)
            # viser defines the setter of `value` apart from its getter, which mypy takes for read-only.
            self.trial_input.value = ALL_TRIALS  # type: ignore[misc]

    def _on_trial(self, _event: viser.GuiEvent[Any]) -> None:
        if self._is_syncing():
            return
        episode = int(self.episode_input.value)
        value = self.trial_input.value
        self._select(self._timeline.segment(episode, None if value == ALL_TRIALS else int(value)))

    def _on_play(self, _event: viser.GuiEvent[Any]) -> None:
        with self._lock:
            self._playback.toggle()
            playing = self._playback.playing
        self.play_button.label = "Pause" if playing else "Play"
        self.play_button.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def _on_step(self, _event: viser.GuiEvent[Any]) -> None:
        with self._lock:
            direction = 1 if self.step_buttons.value == NEXT_FRAME else -1
            frame = self._timeline.frame_at(self._segment, self._playback.position_s)
            frame = self._timeline.neighbour(self._segment, frame, direction)
            self._playback.seek(self._timeline.position_of(self._segment, frame))

    def _on_speed(self, _event: viser.GuiEvent[Any]) -> None:
        with self._lock:
            self._playback.set_speed(SPEEDS[[speed_label(s) for s in SPEEDS].index(self.speed_input.value)])

    def _on_loop(self, _event: viser.GuiEvent[Any]) -> None:
        with self._lock:
            self._playback.loop = self.loop_input.value

    def _on_time(self, _event: viser.GuiEvent[Any]) -> None:
        if self._is_syncing():
            return
        with self._lock:
            self._playback.seek(float(self.time_input.value))

    # -- drawing (main thread) ------------------------------------------------------------------
    def draw(self, wall_s: float = 0.0) -> None:
        """Advance the play head by ``wall_s`` and draw what changed."""
        with self._lock:
            self._playback.advance(wall_s)
            segment, segment_changed = self._segment, self._segment_changed
            self._segment_changed = False
            frame = self._timeline.frame_at(segment, self._playback.position_s)
            position_s, playing = self._playback.position_s, self._playback.playing
        if not segment_changed and frame == self._shown_frame:
            return
        with self._server.atomic():
            if segment_changed:
                self._draw_segment(segment)
            self._draw_frame(frame)
        now = time.monotonic()
        if segment_changed or not playing or now - self._last_panel_s >= PANEL_PERIOD_S:
            self._last_panel_s = now
            self._draw_panel(segment, frame, position_s)

    def _draw_segment(self, segment: Segment) -> None:
        self._path.points = polyline_segments(self._trajectories.fingertip_m[segment.start : segment.stop])
        self._path.visible = segment.trial is None
        for node in self._target_nodes:
            node.remove()
        self._target_nodes = []
        if self._pose.target_geom is not None:
            self._target_nodes = [
                self._server.scene.add_icosphere(
                    f"/replay/targets/trial_{target.trial}",
                    radius=target.radius_m,
                    color=OTHER_TARGET_RGB,
                    opacity=OTHER_TARGET_OPACITY,
                    position=target.position_m,
                    cast_shadow=False,
                )
                for target in segment_targets(self._trajectories, segment)
            ]
        self.time_input.max = max(segment.duration_s, self.time_input.step)
        self._shown_trial = None

    def _draw_frame(self, frame: int) -> None:
        t = self._trajectories
        self._pose.apply(frame)
        self._scene.update_from_mjdata(self._pose.data)
        trial = self._timeline.trial_of(frame)
        if trial != self._shown_trial:
            self._shown_trial = trial
            trial_segment = self._timeline.segment(int(t.episode[frame]), trial)
            self._trial_path.points = polyline_segments(t.fingertip_m[trial_segment.start : trial_segment.stop])
        if self._pose.target_geom is not None:
            radius = float(t.target_radius_m[frame])
            self._target.position = t.target_m[frame].astype(np.float64)
            self._target.radius = radius
            self._target.color = (
                TARGET_INSIDE_RGB if is_inside(t.fingertip_m[frame], t.target_m[frame], radius) else TARGET_RGB
            )
        segments, owners = self._pose.muscle_paths()
        colours = np.repeat(activation_colours(t.activation[frame][owners])[:, None, :], 2, axis=1)
        if segments.shape == self._muscles.points.shape:
            self._muscles.points = segments
            self._muscles.colors = colours
        else:
            self._muscles = self._server.scene.add_line_segments(
                "/replay/muscles", segments, colours, thickness=MUSCLE_THICKNESS_M
            )
        self._shown_frame = frame

    def _draw_panel(self, segment: Segment, frame: int, position_s: float) -> None:
        t = self._trajectories
        episode, trial = int(t.episode[frame]), self._timeline.trial_of(frame)
        outcome = self._outcomes.get((episode, trial))
        result = ""
        if outcome is not None:
            result = f" (hit in {outcome.movement_time_s:.2f} s)" if outcome.hit else " (missed)"
        inside = self._pose.target_geom is not None and is_inside(
            t.fingertip_m[frame], t.target_m[frame], float(t.target_radius_m[frame])
        )
        # The id and data attributes let a browser test see which frame the page shows.
        self.status.content = (
            f'<div id="{STATUS_ELEMENT_ID}" data-episode="{episode}" data-trial="{trial}" data-frame="{frame}" '
            'style="font-size:0.85em;padding:0 1em">'
            f"<b>Episode</b> {episode} · <b>trial</b> {trial}{result}<br/>"
            f"<b>Time</b> {position_s:.2f} / {segment.duration_s:.2f} s · frame {frame - segment.start + 1} of "
            f"{segment.stop - segment.start}{' · <b>inside the target</b>' if inside else ''}</div>"
        )
        with self._syncing():
            self.time_input.value = round(position_s, 3)  # type: ignore[misc]
        self._bars.content = activation_bars_html(t.muscle_names, t.activation[frame])
        if self._eye is not None:
            rgb, _ = self._eye.render(self._pose.model, self._pose.data)
            assert rgb is not None  # the view asks for colour
            self._eye_image.image = rgb

    # -- loop -----------------------------------------------------------------------------------
    def run(self, *, idle_s: float, stop: threading.Event) -> None:
        """Play until ``stop`` is set or no browser has been connected for ``idle_s`` seconds."""
        last_tick = last_client = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            self.draw(now - last_tick)
            last_tick = now
            if self._server.get_clients():
                last_client = now
            elif now - last_client > idle_s:
                logger.info("no browser for %g s; stopping", idle_s)
                return
            stop.wait(max(0.0, FRAME_PERIOD_S - (time.monotonic() - now)))
