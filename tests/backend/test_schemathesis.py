"""Property-based tests of every operation in /openapi.json against the real server: no input makes it answer 5xx.

Schemathesis generates requests from the schema, valid and invalid ones (random bytes for device uploads), and
sends them with alice's token; `not_a_server_error` fails on any 5xx. Its pytest plugin (``from_fixture``) does
not run under pytest 9, so the test builds one Hypothesis test per operation itself.
"""

from __future__ import annotations

from typing import Any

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


def _examples(operation: APIOperation) -> int:
    return MAX_EXAMPLES_WITH_CHECKER if operation.method.upper() == "POST" else MAX_EXAMPLES


def _server_errors(operation: APIOperation, token: str) -> str | None:
    """The first request to ``operation`` that got a 5xx, described, or None."""
    cases = st.one_of(operation.as_strategy(mode) for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE))

    # No shrinking: a failure is reported as found, which keeps the run within its time.
    @given(case=cases)
    @settings(
        max_examples=_examples(operation),
        deadline=None,
        database=None,
        phases=[Phase.explicit, Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    def check(case: schemathesis.Case) -> None:
        case.call_and_validate(checks=[not_a_server_error], headers={"Authorization": f"Bearer {token}"})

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
    failures = [failure for operation in operations if (failure := _server_errors(operation, alice))]
    assert not failures, "\n\n".join(failures)


def test_offset_beyond_64_bits_is_refused(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        response = client.get("/api/v1/jobs", params={"offset": MAX_INT64 + 1})
    assert response.status_code == 422
