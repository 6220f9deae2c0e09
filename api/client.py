"""Python client for the uniplan service; needs only httpx and pydantic.

>>> from api.client import PlannerClient
>>> with PlannerClient("http://127.0.0.1:8000") as client:          # doctest: +SKIP
...     plan = client.plan({"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}})
...     plan.status, plan.cost.total

Failures raise one class per kind, all :class:`PlannerError` carrying the problem+json
fields: :class:`InvalidProblemError` (422), :class:`UnauthorizedError` (401),
:class:`PayloadTooLargeError` (413), :class:`OverloadedError` (503),
:class:`DeadlineExceededError` (504 or a client-side timeout), :class:`ServerError` (other
5xx) and :class:`PlannerConnectionError`. 503s and connection errors are retried with
exponential back-off (honouring Retry-After); 4xx never are. Inputs are validated against
the wire models before sending, so most bad fields raise :class:`InvalidProblemError`
without a round trip (``status`` is then None).
"""

from __future__ import annotations

import asyncio
import time
from typing import Any, TypeVar

import httpx
from pydantic import BaseModel, ValidationError

from api.models import FieldProblem, Health, Plan, Problem, Rollout, RolloutRequest

Model = TypeVar("Model", bound=BaseModel)


class PlannerError(Exception):
    """Base of every client error, with the problem+json fields of the response."""

    def __init__(
        self,
        message: str,
        status: int | None = None,
        title: str = "",
        detail: str = "",
        errors: list[FieldProblem] | None = None,
        request_id: str | None = None,
    ) -> None:
        super().__init__(message)
        self.status = status
        self.title = title
        self.detail = detail
        self.errors = errors or []
        self.request_id = request_id


class InvalidProblemError(PlannerError):
    """422: the input is invalid; :attr:`errors` names each bad field."""


class UnauthorizedError(PlannerError):
    """401: missing or wrong API key."""


class PayloadTooLargeError(PlannerError):
    """413: the body exceeds the server's limit."""


class OverloadedError(PlannerError):
    """503: the server is at capacity (after the client's retries)."""


class DeadlineExceededError(PlannerError):
    """504 from the server, or the client's own timeout."""


class ServerError(PlannerError):
    """500 or another unexpected status."""


class PlannerConnectionError(PlannerError):
    """The server could not be reached (after the client's retries)."""


_BY_STATUS: dict[int, type[PlannerError]] = {
    401: UnauthorizedError,
    413: PayloadTooLargeError,
    422: InvalidProblemError,
    503: OverloadedError,
    504: DeadlineExceededError,
}


def _error(response: httpx.Response) -> PlannerError:
    try:
        body = response.json()
    except ValueError:
        body = {}
    if not isinstance(body, dict):
        body = {}
    errors = [
        FieldProblem.model_validate(e)
        for e in body.get("errors") or []
        if isinstance(e, dict) and "field" in e and "message" in e
    ]
    cls = _BY_STATUS.get(response.status_code, ServerError)
    detail = str(body.get("detail", ""))
    return cls(
        f"{response.status_code} {body.get('title', response.reason_phrase)}: {detail}",
        status=response.status_code,
        title=str(body.get("title", "")),
        detail=detail,
        errors=errors,
        request_id=body.get("request_id") or response.headers.get("x-request-id"),
    )


def _body(value: BaseModel | dict[str, Any], model: type[BaseModel]) -> dict[str, Any]:
    """The JSON body, validated here first: a bad field raises before any request is sent."""
    try:
        validated = value if isinstance(value, model) else model.model_validate(value)
    except ValidationError as exc:
        errors = [
            FieldProblem(field=".".join(str(p) for p in e["loc"]) or "body", message=e["msg"])
            for e in exc.errors()
        ]
        detail = "; ".join(f"{e.field}: {e.message}" for e in errors)
        raise InvalidProblemError(
            f"invalid input: {detail}", title="Invalid input", detail=detail, errors=errors
        ) from None
    return validated.model_dump(mode="json", exclude_none=False)


class _Base:
    def __init__(self, retries: int, backoff: float, max_backoff: float) -> None:
        self.retries = retries
        self.backoff = backoff
        self.max_backoff = max_backoff

    def _delay(self, attempt: int, response: httpx.Response | None) -> float:
        if response is not None:
            after = response.headers.get("retry-after", "")
            if after.replace(".", "", 1).isdigit():
                return min(float(after), self.max_backoff)
        return min(self.backoff * 2**attempt, self.max_backoff)

    def _after_transport_error(self, exc: httpx.TransportError, attempt: int) -> float:
        """Seconds to wait before retrying a connection error; raises if no retry is due."""
        if isinstance(exc, httpx.TimeoutException):
            raise DeadlineExceededError(f"no answer within the client timeout: {exc}") from exc
        if attempt == self.retries:
            raise PlannerConnectionError(f"cannot reach the server: {exc}") from exc
        return self._delay(attempt, None)

    def _outcome(self, response: httpx.Response, model: type[Model], attempt: int) -> Model | float:
        """The parsed body, or seconds to wait before retrying a 503; raises otherwise."""
        if response.status_code == 503 and attempt < self.retries:
            return float(self._delay(attempt, response))
        if response.is_success:
            return model.model_validate(response.json())
        raise _error(response)

    def _headers(self, api_key: str | None) -> dict[str, str]:
        return {"X-API-Key": api_key} if api_key else {}


class PlannerClient(_Base):
    """Synchronous client.

    Parameters
    ----------
    base_url : str
        e.g. ``http://127.0.0.1:8000``.
    api_key : str, optional
        Sent as ``X-API-Key``.
    timeout : float or httpx.Timeout
        Client-side timeout, s (connect, read, write, pool).
    retries : int
        Extra attempts after a 503 or a connection error.
    backoff, max_backoff : float
        First back-off delay and its cap, s (doubling each retry).
    transport : httpx.BaseTransport, optional
        For tests, e.g. a WSGI/ASGI transport.
    """

    def __init__(
        self,
        base_url: str,
        *,
        api_key: str | None = None,
        timeout: float | httpx.Timeout = 30.0,
        retries: int = 3,
        backoff: float = 0.1,
        max_backoff: float = 5.0,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        super().__init__(retries, backoff, max_backoff)
        self._http = httpx.Client(
            base_url=base_url, timeout=timeout, transport=transport, headers=self._headers(api_key)
        )

    def __enter__(self) -> PlannerClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def plan(self, problem: Problem | dict[str, Any]) -> Plan:
        """``POST /v1/plans``."""
        return self._call("POST", "/v1/plans", Plan, _body(problem, Problem))

    def rollout(self, request: RolloutRequest | dict[str, Any]) -> Rollout:
        """``POST /v1/rollouts``."""
        return self._call("POST", "/v1/rollouts", Rollout, _body(request, RolloutRequest))

    def health(self) -> Health:
        return self._call("GET", "/healthz", Health)

    def ready(self) -> Health:
        return self._call("GET", "/readyz", Health)

    def _call(
        self, method: str, path: str, model: type[Model], body: dict[str, Any] | None = None
    ) -> Model:
        for attempt in range(self.retries + 1):
            try:
                response = self._http.request(method, path, json=body)
            except httpx.TransportError as exc:
                time.sleep(self._after_transport_error(exc, attempt))
                continue
            outcome = self._outcome(response, model, attempt)
            if isinstance(outcome, float):
                time.sleep(outcome)
                continue
            return outcome
        raise AssertionError("unreachable")


class AsyncPlannerClient(_Base):
    """Asynchronous client; the same parameters as :class:`PlannerClient`."""

    def __init__(
        self,
        base_url: str,
        *,
        api_key: str | None = None,
        timeout: float | httpx.Timeout = 30.0,
        retries: int = 3,
        backoff: float = 0.1,
        max_backoff: float = 5.0,
        transport: httpx.AsyncBaseTransport | None = None,
    ) -> None:
        super().__init__(retries, backoff, max_backoff)
        self._http = httpx.AsyncClient(
            base_url=base_url, timeout=timeout, transport=transport, headers=self._headers(api_key)
        )

    async def __aenter__(self) -> AsyncPlannerClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._http.aclose()

    async def plan(self, problem: Problem | dict[str, Any]) -> Plan:
        return await self._call("POST", "/v1/plans", Plan, _body(problem, Problem))

    async def rollout(self, request: RolloutRequest | dict[str, Any]) -> Rollout:
        return await self._call("POST", "/v1/rollouts", Rollout, _body(request, RolloutRequest))

    async def health(self) -> Health:
        return await self._call("GET", "/healthz", Health)

    async def ready(self) -> Health:
        return await self._call("GET", "/readyz", Health)

    async def _call(
        self, method: str, path: str, model: type[Model], body: dict[str, Any] | None = None
    ) -> Model:
        for attempt in range(self.retries + 1):
            try:
                response = await self._http.request(method, path, json=body)
            except httpx.TransportError as exc:
                await asyncio.sleep(self._after_transport_error(exc, attempt))
                continue
            outcome = self._outcome(response, model, attempt)
            if isinstance(outcome, float):
                await asyncio.sleep(outcome)
                continue
            return outcome
        raise AssertionError("unreachable")
