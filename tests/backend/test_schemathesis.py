"""Property-based tests of every operation in /openapi.json against the real server: no input makes it answer 5xx.

Schemathesis generates requests from the schema, valid and invalid ones (random bytes for device uploads), and
sends them with alice's token; `not_a_server_error` fails on any 5xx. Its pytest plugin (``from_fixture``) does
not run under pytest 9, so the test builds one Hypothesis test per operation itself.

JSON has no NaN or Infinity and Schemathesis generates neither, but Python's JSON parser reads both; so every
generated JSON body is also sent with its numbers replaced by NaN, the infinities, and numbers past 64 bits and
past double precision.
"""

from __future__ import annotations

import json
import math
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.schemas import APIOperation

from tests.backend.conftest import Server

#: Examples per operation; submits and uploads start a checker process each, so they get fewer.
MAX_EXAMPLES = 50
MAX_EXAMPLES_WITH_CHECKER = 25
MAX_INT64 = 2**63 - 1
#: The checkers start MuJoCo in a child process; a busy machine takes seconds.
REQUEST_TIMEOUT_S = 60.0


#: What a JSON body's numbers become in the extreme variant of a request.
EXTREME_NUMBERS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 2**64, -(2**63) - 1, 10**400)


def _with_numbers(value: Any, draw: st.DrawFn) -> Any:
    """``value`` with each number (booleans aside) replaced by one of `EXTREME_NUMBERS`."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int | float):
        return draw(st.sampled_from(EXTREME_NUMBERS))
    if isinstance(value, dict):
        return {key: _with_numbers(item, draw) for key, item in value.items()}
    if isinstance(value, list):
        return [_with_numbers(item, draw) for item in value]
    return value


def _send_extreme(case: schemathesis.Case, base_url: str, token: str, draw: st.DrawFn) -> None:
    """The case's JSON body with extreme numbers, written as Python writes them (``NaN``, ``Infinity``)."""
    if not isinstance(case.body, dict | list) or case.media_type != "application/json":
        return
    body = json.dumps(_with_numbers(case.body, draw), allow_nan=True)
    response = httpx.request(
        case.method,
        base_url + case.formatted_path,
        params=case.query,
        content=body.encode(),
        headers={"Authorization": f"Bearer {token}", "content-type": "application/json"},
        timeout=REQUEST_TIMEOUT_S,
    )
    assert response.status_code < 500, f"{case.method} {case.formatted_path} {body[:300]} -> {response.status_code}"


def _examples(operation: APIOperation) -> int:
    return MAX_EXAMPLES_WITH_CHECKER if operation.method.upper() == "POST" else MAX_EXAMPLES


def _server_errors(operation: APIOperation, base_url: str, token: str) -> str | None:
    """The first request to ``operation`` that got a 5xx, described, or None."""
    cases = st.one_of(operation.as_strategy(mode) for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE))

    # No shrinking: a failure is reported as found, which keeps the run within its time.
    @given(case=cases, data=st.data())
    @settings(
        max_examples=_examples(operation),
        deadline=None,
        database=None,
        phases=[Phase.explicit, Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    def check(case: schemathesis.Case, data: st.DataObject) -> None:
        case.call_and_validate(checks=[not_a_server_error], headers={"Authorization": f"Bearer {token}"})
        _send_extreme(case, base_url, token, data.draw)

    try:
        check()
    except Exception as error:
        return f"{operation.label}: {error}"
    return None


@pytest.mark.slow
def test_no_request_gets_a_server_error(server: Server, alice: str) -> None:
    config: dict[str, Any] = {
        "headers": {"Authorization": f"Bearer {alice}"},
        "request-timeout": REQUEST_TIMEOUT_S,
        # Alice's token on every request; requests without it are covered by test_api.
        "generation": {"with-security-parameters": False},
    }
    schema = schemathesis.openapi.from_url(
        f"{server.base_url}/openapi.json", config=schemathesis.Config.from_dict(config)
    )
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) > 5
    # /healthz answers 503 by design while no worker runs (these servers have none); test_api checks it.
    operations = [operation for operation in operations if operation.path != "/healthz"]
    failures = [failure for operation in operations if (failure := _server_errors(operation, server.base_url, alice))]
    assert not failures, "\n\n".join(failures)


def test_offset_beyond_64_bits_is_refused(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        response = client.get("/api/v1/jobs", params={"offset": MAX_INT64 + 1})
    assert response.status_code == 422
