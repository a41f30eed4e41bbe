"""The same flow on the Redis broker: a training job and an evaluation of it."""

from __future__ import annotations

import pytest

from tests.worker.conftest import TINY_TRAINING, Stack


@pytest.mark.slow
def test_training_and_evaluation_through_redis(redis_stack: Stack) -> None:
    stack, token = redis_stack, redis_stack.alice
    trained = stack.wait_until_finished(token, stack.submit(token, "train", TINY_TRAINING)["id"])
    assert trained["status"] == "succeeded", trained
    assert trained["progress"]["steps_done"] == 256
    evaluation = stack.submit(token, "evaluate", {"user": trained["id"], "episodes": 1, "rate_hz": 20})
    evaluated = stack.wait_until_finished(token, evaluation["id"])
    assert evaluated["status"] == "succeeded", evaluated
    with stack.server.client(token) as client:
        summary = client.get(f"/api/v1/jobs/{evaluated['id']}/summary")
    assert summary.status_code == 200 and summary.json()["episodes"] == 1
