"""One way in for every request body: ``JsonBodyGuard`` (ASGI middleware) reads the body once and
refuses, before any route sees it, whatever JSON cannot carry safely into this API:

* a body over ``MAX_BODY_BYTES`` → HTTP 413 (also from its Content-Length, before it is read);
* nesting deeper than ``MAX_DEPTH`` arrays/objects (measured before the parser runs: Python's
  parser recurses, and ~1000 levels raise RecursionError);
* a number literal longer than ``MAX_NUMBER_CHARS``, an integer beyond ±2^53 (what a double
  holds exactly, RFC 7493 I-JSON), a decimal number outside a double's range (``1e999``);
* ``NaN``, ``Infinity``, ``-Infinity`` (not JSON; Python's parser accepts them);
* a lone UTF-16 surrogate (``"\\ud800"``) in a string or a key: not a Unicode character, it
  cannot be encoded in any answer;
* a key given twice in one object (which one wins would be the parser's choice, not the caller's);
* anything that is not JSON text in UTF-8.

Each refusal is a 422 in the API's documented shape (``app/api/errors.py``), one item naming
where (``loc`` ends with the field) and why (``msg`` starts with the field's name), so every
route answers the same body the same way. The guard sits inside the access control: a viewer's
operator request is refused for its token before its body is read.
"""
from __future__ import annotations

import json
import re
from typing import Any, Iterable

import numpy as np

BODY_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
MAX_BODY_BYTES = 64 * 1024  # the largest body of this API (a survey's settings) is under 2 KiB
MAX_DEPTH = 32  # arrays/objects inside each other; no body of this API goes past 3
MAX_NUMBER_CHARS = 64  # a number literal's length (digits, sign, point, exponent)
MAX_EXACT_INT = 2 ** 53  # |n| beyond this, a JSON number no longer means one integer (RFC 7493)
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"?', re.DOTALL)  # a JSON string, or an unterminated one to the end


class _Bad:
    """What a parser hook found wrong with one value; located by the walk that follows."""

    def __init__(self, msg: str, kind: str) -> None:
        self.msg = msg
        self.kind = kind


class _Object(dict):
    duplicate: Any = None


def _pairs(pairs: list[tuple[str, Any]]) -> _Object:
    obj = _Object(pairs)
    if len(obj) != len(pairs):
        seen: set = set()
        for key, _ in pairs:
            if key in seen:
                obj.duplicate = key
                break
            seen.add(key)
    return obj


def _number_text(text: str) -> str:
    return text if len(text) <= 24 else f"{text[:12]}…{text[-6:]} ({len(text)} characters)"


def _int(text: str):
    if len(text) > MAX_NUMBER_CHARS:
        return _Bad(f"a {len(text.lstrip('-'))}-digit integer is far beyond ±2^53; send at most "
                    f"{MAX_NUMBER_CHARS} characters", "number_too_large")
    value = int(text)
    if abs(value) > MAX_EXACT_INT:
        return _Bad(f"{_number_text(text)} is beyond ±2^53 ({MAX_EXACT_INT}), where JSON numbers stop being exact",
                    "number_too_large")
    return value


def _float(text: str):
    if len(text) > MAX_NUMBER_CHARS:
        return _Bad(f"a number written with {len(text)} characters; at most {MAX_NUMBER_CHARS}", "number_too_long")
    value = float(text)
    if value in (float("inf"), float("-inf")):
        return _Bad(f"{_number_text(text)} is outside the range of a double-precision number", "number_too_large")
    return value


def _constant(literal: str):
    return _Bad(f"{literal} is not a number JSON allows; send a finite number", "finite_number")


def nesting_depth(body: bytes) -> int:
    """The deepest nesting of arrays/objects in a JSON text (brackets inside strings not counted),
    without parsing it: linear in the body's size, no recursion."""
    if body.count(b"[") + body.count(b"{") <= MAX_DEPTH:
        return body.count(b"[") + body.count(b"{")  # an upper bound, and already small enough
    bare = np.frombuffer(_STRING.sub(b'""', body), dtype=np.uint8)
    step = np.isin(bare, (91, 123)).astype(np.int32) - np.isin(bare, (93, 125)).astype(np.int32)
    return int(np.cumsum(step).max(initial=0))


def _key_text(key: Any) -> Any:
    if isinstance(key, str):
        return key.encode("utf-8", "backslashreplace").decode("utf-8")  # a lone surrogate as \ud800
    return key


def _lone_surrogate(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def _first_problem(value: Any, path: list) -> tuple[list, str, str] | None:
    if isinstance(value, _Bad):
        return path, value.msg, value.kind
    if isinstance(value, str):
        if _lone_surrogate(value):
            return path, "a lone UTF-16 surrogate is not a Unicode character; send valid text", "string_unicode"
        return None
    if isinstance(value, dict):
        for key in value:
            if _lone_surrogate(key):
                return [*path, _key_text(key)], ("the key holds a lone UTF-16 surrogate, which is not a Unicode "
                                                 "character; send valid text"), "string_unicode"
        if getattr(value, "duplicate", None) is not None:
            return [*path, value.duplicate], "the key appears twice in one object; send each key once", "duplicate_key"
        items: Iterable = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        found = _first_problem(item, [*path, key])
        if found is not None:
            return found
    return None


def _item(path: list, msg: str, kind: str) -> dict:
    where = ".".join(str(p) for p in path)
    return {"loc": ["body", *path], "msg": f"{where}: {msg}" if where else f"body: {msg}", "type": kind}


def body_problem(body: bytes) -> list[dict] | None:
    """The 422 detail for a request body this API refuses (module docstring), else None.
    An empty body is left to the route (a route without a body takes one)."""
    if not body.strip():
        return None
    depth = nesting_depth(body)
    if depth > MAX_DEPTH:
        return [_item([], f"nested {depth} levels deep; at most {MAX_DEPTH} levels are accepted", "json_too_deep")]
    try:
        doc = json.loads(body, object_pairs_hook=_pairs, parse_int=_int, parse_float=_float,
                         parse_constant=_constant)
    except UnicodeDecodeError as exc:
        return [_item([], f"not UTF-8 text (byte {exc.start})", "json_invalid")]
    except (ValueError, RecursionError) as exc:
        return [_item([], f"malformed JSON: {exc}", "json_invalid")]
    found = _first_problem(doc, [])
    if found is None:
        return None
    return [_item(*found)]


def _is_json(headers: list[tuple[bytes, bytes]]) -> bool:
    for key, value in headers:
        if key.lower() == b"content-type":
            return b"json" in value.lower()
    return True  # no content type: FastAPI reads the body as JSON


def _declared_length(headers: list[tuple[bytes, bytes]]) -> int | None:
    for key, value in headers:
        if key.lower() == b"content-length":
            try:
                return int(value)
            except ValueError:
                return None
    return None


async def _answer(scope, receive, send, status: int, content: Any) -> None:
    from app.api.errors import SafeJSONResponse

    await SafeJSONResponse(status_code=status, content=content)(scope, receive, send)


class JsonBodyGuard:
    """ASGI middleware: every JSON request body passes ``body_problem`` before a route sees it
    (413 for a body over MAX_BODY_BYTES, 422 naming the problem otherwise)."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http" or scope["method"] not in BODY_METHODS or not _is_json(scope["headers"]):
            await self.app(scope, receive, send)
            return
        too_big = {"detail": f"request body over {MAX_BODY_BYTES} bytes"}
        declared = _declared_length(scope["headers"])
        if declared is not None and declared > MAX_BODY_BYTES:
            await _answer(scope, receive, send, 413, too_big)
            return
        messages = []
        chunks = []
        size = 0
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                break  # a disconnect: let the app see it
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            if size > MAX_BODY_BYTES:
                await _answer(scope, receive, send, 413, too_big)
                return
            if not message.get("more_body", False):
                break
        if messages[-1]["type"] == "http.request":
            detail = body_problem(b"".join(chunks))
            if detail is not None:
                await _answer(scope, receive, send, 422, {"detail": detail})
                return
        pending = list(messages)

        async def replay():
            if pending:
                return pending.pop(0)
            return await receive()
        await self.app(scope, replay, send)
