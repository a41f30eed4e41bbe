"""Replays through the real server: ``POST /api/v1/jobs/{id}/replay``, then the viewer's page and websocket
through the ``/replay/<token>/`` proxy, for a real (short) evaluation's results.

The jobs are written through the backend's database layer, their results folder copied from one evaluation
run here (a tiny scene's for the tests of the viewers' lifetime), as a worker would have left them.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from sqlalchemy import select
from websockets.exceptions import InvalidStatus
from websockets.sync.client import ClientConnection, connect

from core.db import create_db_engine, create_session_factory
from core.job_files import JobFiles
from core.models import Job, JobKind, JobStatus, User, utc_now
from core.settings import Settings
from frontend.viewer import TOKEN_HEADER
from tests.backend.conftest import Server, free_port, running_server, server_env
from tests.frontend.tiny_results import write_tiny_results
from tests.frontend.viser_messages import MODEL_MESSAGES, OVERLAY_MESSAGES, VISER_SUBPROTOCOL, read_backlog

#: Long enough that a viewer outlives the gaps between a test's requests on a busy machine.
IDLE_S = 60
#: The scene arrives in a few seconds; a busy machine takes longer.
SCENE_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class ReplayStack:
    server: Server
    alice: str
    bob: str
    results: Path

    def add_job(self, owner: str, kind: JobKind = JobKind.EVALUATE, status: JobStatus = JobStatus.SUCCEEDED) -> str:
        """A job of ``owner`` as a worker leaves it; a succeeded evaluation gets the stored results."""
        settings = Settings(simuser_data_dir=self.server.data_dir, database_url=self.server.env.get("DATABASE_URL", ""))
        engine = create_db_engine(settings)
        try:
            with create_session_factory(engine)() as session:
                owner_id = session.scalars(select(User.id).where(User.name == owner)).one()
                job = Job(owner_id=owner_id, kind=kind.value, status=status.value, config={"user": "pointing"})
                job.started_at = job.finished_at = utc_now()
                session.add(job)
                session.commit()
                job_id = job.id
        finally:
            engine.dispose()
        if kind == JobKind.EVALUATE and status == JobStatus.SUCCEEDED:
            shutil.copytree(self.results, JobFiles.of(settings.artifacts_dir, job_id).results_dir)
        return job_id

    def open(self, token: str, job_id: str) -> str:
        with self.server.client(token) as client:
            response = client.post(f"/api/v1/jobs/{job_id}/replay")
        assert response.status_code == 200, response.text
        url: str = response.json()["url"]
        return url

    def socket(self, url: str) -> ClientConnection:
        ws_url = self.server.base_url.replace("http://", "ws://") + url.rstrip("/")
        return connect(ws_url, subprotocols=[VISER_SUBPROTOCOL], max_size=None, open_timeout=30)


@pytest.fixture(scope="module")
def evaluation_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """What `sim.evaluation.evaluate` writes for one short episode of the shipped user."""
    from sim.evaluation import evaluate

    folder = tmp_path_factory.mktemp("evaluation")
    evaluate("pointing", folder, episodes=1, rate_hz=20.0)
    return folder


def _stack(tmp_path_factory: pytest.TempPathFactory, results: Path, **settings: str) -> Iterator[ReplayStack]:
    env = server_env(tmp_path_factory.mktemp("data"), None, free_port())
    env.update(settings)
    with running_server(env, tmp_path_factory.mktemp("logs") / "server.log") as server:
        yield ReplayStack(server, server.create_user("alice"), server.create_user("bob"), results)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory, evaluation_results: Path) -> Iterator[ReplayStack]:
    # Room for every viewer the tests of this module open (each runs until the module ends).
    yield from _stack(tmp_path_factory, evaluation_results, REPLAY_IDLE_S=str(IDLE_S), REPLAY_MAX_VIEWERS="6")


def _viewer_pids(results_dir: Path) -> list[int]:
    """Processes whose command line names ``results_dir``: the viewers of that job."""
    pids = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            arguments = cmdline.read_bytes().split(b"\0")
        except OSError:
            continue
        if b"frontend.viewer" in arguments and str(results_dir).encode() in arguments:
            pids.append(int(cmdline.parent.name))
    # A viewer forking a helper shows the helper with its own command line until the helper execs: not a viewer.
    return [pid for pid in pids if _parent_pid(pid) not in pids]


def _parent_pid(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[1])  # the field after the state, past the parenthesised name


def _listening_ports(pid: int) -> list[int]:
    """The TCP ports that process ``pid`` listens on, from /proc."""
    sockets = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with contextlib.suppress(OSError):
            sockets.add(os.readlink(fd).removeprefix("socket:[").removesuffix("]"))
    ports = []
    for line in Path(f"/proc/{pid}/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        listening = fields[3] == "0A"
        if listening and fields[9] in sockets:
            ports.append(int(fields[1].split(":")[1], 16))
    return ports


def _parent_pid(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def _wait_until(condition: object, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if callable(condition) and condition():
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_the_owner_opens_a_replay_and_its_scene_arrives_through_the_proxy(stack: ReplayStack) -> None:
    job_id = stack.add_job("alice")
    started = time.monotonic()
    url = stack.open(stack.alice, job_id)
    opened_s = time.monotonic() - started
    assert url.startswith("/replay/") and url.endswith("/") and len(url.split("/")[2]) >= 40

    with stack.server.client() as anonymous:
        page = anonymous.get(url)
        page_s = time.monotonic() - started
        assert page.status_code == 200 and "<html" in page.text.lower()
        assert page.headers["referrer-policy"] == "no-referrer"
        redirect = anonymous.get(url.rstrip("/"), follow_redirects=False)
        assert redirect.status_code == 307 and redirect.headers["location"] == url

    with stack.socket(url) as socket:
        assert socket.subprotocol == VISER_SUBPROTOCOL
        messages, first_scene_s = read_backlog(socket, SCENE_TIMEOUT_S)
        socket_s = time.monotonic() - started
    scene_s = page_s + first_scene_s
    types = {message["type"] for message in messages}
    assert MODEL_MESSAGES | OVERLAY_MESSAGES | {"GuiSliderMessage", "GuiHtmlMessage"} <= types
    names = {message.get("name") for message in messages}
    assert {"/replay/path", "/replay/trial_path", "/replay/muscles", "/replay/target"} <= names
    assert any(str(name).startswith("/bodies/user/") for name in names)
    labels = {message.get("props", {}).get("label") for message in messages}
    assert {"Episode", "Trial", "Speed", "Time (s)", "Play"} <= labels
    status = next(
        m for m in messages if m["type"] == "GuiHtmlMessage" and 'id="simuser-replay-status"' in m["props"]["content"]
    )
    assert 'data-episode="0" data-trial="0"' in status["props"]["content"]
    print(
        f"\nreplay timings: POST {opened_s:.2f} s, page {page_s:.2f} s, first model message {scene_s:.2f} s, "
        f"whole scene {socket_s:.2f} s"
    )

    # The same job's viewer is reused while it runs.
    started = time.monotonic()
    assert stack.open(stack.alice, job_id) == url
    assert time.monotonic() - started < 5


@pytest.mark.slow
def test_nobody_else_opens_or_guesses_a_replay(stack: ReplayStack) -> None:
    job_id = stack.add_job("alice")
    with stack.server.client(stack.bob) as bob, stack.server.client() as anonymous:
        assert bob.post(f"/api/v1/jobs/{job_id}/replay").status_code == 404
        assert bob.post("/api/v1/jobs/00000000-0000-4000-8000-000000000000/replay").status_code == 404
        assert anonymous.post(f"/api/v1/jobs/{job_id}/replay").status_code == 401
        guessed = f"/replay/{secrets.token_urlsafe(32)}/"
        missing = anonymous.get(guessed)
        assert missing.status_code == 404 and "no such replay" in missing.json()["detail"]
    with pytest.raises(InvalidStatus) as refused:
        stack.socket(guessed)
    assert refused.value.response.status_code == 404


@pytest.mark.slow
def test_a_control_character_in_a_replay_path_is_404(stack: ReplayStack) -> None:
    # Carol's own: alice and bob keep their replay quota for the other tests.
    carol = stack.server.create_user("carol")
    url = stack.open(carol, stack.add_job("carol"))
    with stack.server.client() as anonymous:
        for path in ("index.html%00.png", "%0d%0aSet-Cookie:%20x=1", "a%7f"):
            response = anonymous.get(f"{url}{path}")
            assert response.status_code == 404, (path, response.text)
        assert anonymous.get(url).status_code == 200


@pytest.mark.slow
def test_only_a_succeeded_evaluation_with_results_has_a_replay(stack: ReplayStack) -> None:
    training = stack.add_job("alice", kind=JobKind.TRAIN)
    running = stack.add_job("alice", status=JobStatus.RUNNING)
    with stack.server.client(stack.alice) as client:
        refused = client.post(f"/api/v1/jobs/{training}/replay")
        assert refused.status_code == 409 and "training job" in refused.json()["detail"]
        refused = client.post(f"/api/v1/jobs/{running}/replay")
        assert refused.status_code == 409 and f"job {running} is running" in refused.json()["detail"]
        succeeded = stack.add_job("alice")
        shutil.rmtree(JobFiles.of(stack.server.artifacts_dir, succeeded).results_dir)
        refused = client.post(f"/api/v1/jobs/{succeeded}/replay")
        assert refused.status_code == 409 and "stored no trajectories.npz or model.mjb" in refused.json()["detail"]


@pytest.mark.slow
def test_two_replays_run_at_once(stack: ReplayStack) -> None:
    first, second = stack.add_job("alice"), stack.add_job("bob")
    first_url, second_url = stack.open(stack.alice, first), stack.open(stack.bob, second)
    assert first_url != second_url
    with stack.socket(first_url) as one, stack.socket(second_url) as other:
        for socket in (one, other):
            types = {message["type"] for message in read_backlog(socket, SCENE_TIMEOUT_S)[0]}
            assert types >= MODEL_MESSAGES | OVERLAY_MESSAGES
        # Both stay live: the GUI state of each arrives on its own socket.
        assert len(_viewer_pids(JobFiles.of(stack.server.artifacts_dir, first).results_dir)) == 1
        assert len(_viewer_pids(JobFiles.of(stack.server.artifacts_dir, second).results_dir)) == 1


@pytest.mark.slow
def test_a_viewer_stops_when_no_browser_shows_it(tmp_path_factory: pytest.TempPathFactory) -> None:
    tiny = write_tiny_results(tmp_path_factory.mktemp("tiny") / "results")
    stacks = _stack(tmp_path_factory, tiny, REPLAY_IDLE_S="3")
    idle = next(stacks)
    job_id = idle.add_job("alice")
    results_dir = JobFiles.of(idle.server.artifacts_dir, job_id).results_dir
    url = idle.open(idle.alice, job_id)
    assert len(_viewer_pids(results_dir)) == 1
    assert _wait_until(lambda: not _viewer_pids(results_dir), 30)
    with idle.server.client() as anonymous:
        assert _wait_until(lambda: anonymous.get(url).status_code == 404, 10)
    # Opening it again starts a new viewer under a new link.
    assert idle.open(idle.alice, job_id) != url
    stacks.close()


@pytest.mark.slow
def test_the_viewers_stop_with_the_server(tmp_path_factory: pytest.TempPathFactory) -> None:
    tiny = write_tiny_results(tmp_path_factory.mktemp("tiny") / "results")
    stacks = _stack(tmp_path_factory, tiny, REPLAY_IDLE_S=str(IDLE_S))
    stopping = next(stacks)
    job_id = stopping.add_job("alice")
    stopping.open(stopping.alice, job_id)
    results_dir = JobFiles.of(stopping.server.artifacts_dir, job_id).results_dir
    assert len(_viewer_pids(results_dir)) == 1
    stacks.close()  # the server shuts down
    assert _wait_until(lambda: not _viewer_pids(results_dir), 15)


@pytest.mark.slow
def test_a_viewers_own_port_answers_only_with_the_token(stack: ReplayStack) -> None:
    job_id = stack.add_job("bob")
    url = stack.open(stack.bob, job_id)
    token = url.split("/")[2]
    [pid] = _viewer_pids(JobFiles.of(stack.server.artifacts_dir, job_id).results_dir)
    [port] = _listening_ports(pid)
    viewer = f"http://127.0.0.1:{port}/"
    # Loopback is shared by every user of the machine: the viewer checks the token itself.
    assert httpx.get(viewer).status_code == 403
    assert httpx.get(viewer, headers={TOKEN_HEADER: secrets.token_urlsafe(32)}).status_code == 403
    assert httpx.get(viewer, headers={TOKEN_HEADER: token}).status_code == 200
    with pytest.raises(InvalidStatus) as refused:
        connect(f"ws://127.0.0.1:{port}/", subprotocols=[VISER_SUBPROTOCOL], open_timeout=30)
    assert refused.value.response.status_code == 403
    with connect(
        f"ws://127.0.0.1:{port}/",
        subprotocols=[VISER_SUBPROTOCOL],
        additional_headers={TOKEN_HEADER: token},
        open_timeout=30,
    ) as socket:
        assert socket.subprotocol == VISER_SUBPROTOCOL


@pytest.mark.slow
def test_replays_are_capped_per_user_and_per_server(tmp_path_factory: pytest.TempPathFactory) -> None:
    tiny = write_tiny_results(tmp_path_factory.mktemp("tiny") / "results")
    stacks = _stack(tmp_path_factory, tiny, REPLAY_MAX_VIEWERS_PER_USER="1", REPLAY_MAX_VIEWERS="2")
    capped = next(stacks)
    carol = capped.server.create_user("carol")
    first, second, bobs, carols = (capped.add_job(owner) for owner in ("alice", "alice", "bob", "carol"))
    url = capped.open(capped.alice, first)
    with capped.server.client(capped.alice) as alice, capped.server.client(carol) as client:
        over = alice.post(f"/api/v1/jobs/{second}/replay")
        assert over.status_code == 429
        assert "you have 1 replays open, the most one user may (REPLAY_MAX_VIEWERS_PER_USER)" in over.json()["detail"]
        # Her open replay is still hers to open again; another user gets one of his own.
        assert capped.open(capped.alice, first) == url
        capped.open(capped.bob, bobs)
        full = client.post(f"/api/v1/jobs/{carols}/replay")
        assert full.status_code == 503 and "2 replays are open" in full.json()["detail"]
    stacks.close()


@pytest.mark.slow
def test_the_viewers_die_with_a_killed_server(tmp_path_factory: pytest.TempPathFactory) -> None:
    tiny = write_tiny_results(tmp_path_factory.mktemp("tiny") / "results")
    stacks = _stack(tmp_path_factory, tiny, REPLAY_IDLE_S=str(IDLE_S))
    killed = next(stacks)
    job_id = killed.add_job("alice")
    killed.open(killed.alice, job_id)
    results_dir = JobFiles.of(killed.server.artifacts_dir, job_id).results_dir
    [pid] = _viewer_pids(results_dir)
    os.kill(_parent_pid(pid), signal.SIGKILL)  # the server, with no chance to stop its viewers
    assert _wait_until(lambda: not _viewer_pids(results_dir), 15)
    stacks.close()
