"""Reading a JSON body so that every body the parser refuses is a 422, as the OpenAPI says.

FastAPI answers 400 ("There was an error parsing the body") to anything ``json.loads`` raises
other than a syntax error: nesting past the interpreter's recursion limit, and integers of
more digits than Python converts (``sys.get_int_max_str_digits``). The solving routes read
their bodies with :class:`JsonRoute` instead.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import HTTPException, Request, Response
from fastapi.routing import APIRoute

TOO_DEEP = "JSON nested too deeply"


class BodyInvalid(HTTPException):
    """A 422 raised while the body is read (FastAPI passes HTTPExceptions through there),
    with its field errors."""

    def __init__(self, errors: list[dict[str, str]]) -> None:
        detail = "; ".join(f"{e['field']}: {e['message']}" for e in errors)
        super().__init__(422, detail)
        self.field_errors = errors


def _number(text: str) -> int | float:
    """An integer too long for ``int`` is past every bound: read it as the infinity it
    rounds to, so that validation names its field ("must be a finite number")."""
    try:
        return int(text)
    except ValueError:
        return float(text)


def parse(body: bytes) -> Any:
    """``json.loads``, with the two refusals above as a 422 or a value validation refuses."""
    try:
        try:
            return json.loads(body)
        except json.JSONDecodeError:
            raise
        except ValueError:  # an integer of too many digits
            return json.loads(body, parse_int=_number)
    except RecursionError:
        raise BodyInvalid([{"field": "body", "message": TOO_DEEP}]) from None


class _JsonRequest(Request):
    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            self._json = parse(await self.body())
        return self._json


class JsonRoute(APIRoute):
    """A route whose JSON body is read by :func:`parse`."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def read_with_parse(request: Request) -> Response:
            return await handler(_JsonRequest(request.scope, request.receive))

        return read_with_parse
