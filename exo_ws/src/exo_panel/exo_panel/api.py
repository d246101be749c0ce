"""The operator panel's HTTP API and page (aiohttp; rclpy-free: the graph is behind ``Actions``).

    GET  /                      the page (web/index.html) and /static/... its files
    GET  /api/status            PanelView.status as JSON
    GET  /api/live              WebSocket: a JSON frame (PanelView.live + the controller's state)
                                every 1/live_rate_hz s; the first message from the client is
                                {"token": "..."} when the token is needed for reading
    POST /api/enable, /api/disable, /api/start, /api/stop, /api/estop, /api/reset, /api/recover
    POST /api/speed, /api/assist  {"value": x}          (m/s; 0..1)
    POST /api/record              {"on": true|false, "name": "..."}

Answers: 200 {"ok": true, "message": ...}; 400 a body that is not the JSON asked for; 401 without
the right bearer token; 403 a POST or WebSocket from another origin; 409 an action the graph
refused (its reason, e.g. start while FAULT); 422 a value outside its range (the reason); 503 the
graph did not answer (which part, in the reason); 500 a failure of the panel itself. Every POST, whatever its answer, is reported to
``on_event`` (the node publishes it on operator_events, so it lands in the bag): who (the
``X-Operator`` header the page sends, and the peer's address), what, the value, accepted or not
and why.

Reads need the token too unless the panel is bound to loopback only (``reads_need_token``): gait
data is patient data.
"""
from __future__ import annotations

import asyncio
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

from aiohttp import WSMsgType, web

from . import access
from .view import PanelView

log = logging.getLogger(__name__)
VALUE = web.RequestKey("value", str)   # a POST's value, for its operator event
ACTIONS = ("enable", "disable", "start", "stop", "estop", "reset", "recover")
VALUES = ("speed", "assist")


class Refused(Exception):
    """The graph refused the action (409); the message is its reason."""


class Invalid(Exception):
    """A value the action cannot take (422); the message says which range."""


class Unavailable(Exception):
    """The part of the graph that does the action did not answer (503)."""


class Actions:
    """What the API asks of the graph; each returns the graph's message or raises Refused,
    Invalid or Unavailable. The panel node implements it with the graph's services."""

    async def action(self, name: str) -> str:   # one of ACTIONS
        raise NotImplementedError

    async def set_value(self, name: str, value: float) -> str:   # one of VALUES
        raise NotImplementedError

    async def record(self, on: bool, name: str) -> str:
        raise NotImplementedError


@dataclass(frozen=True)
class Event:
    """One operator action, as published on operator_events."""
    stamp: float        # s since the epoch, when the request arrived
    who: str            # the operator's name as the page gives it, and the peer address
    action: str
    value: str          # the request's value ("" none)
    accepted: bool
    status: int         # the HTTP answer
    reason: str


def make_app(view: PanelView, actions: Actions, token: str, *, reads_need_token: bool, web_root: Path,
             vendor_root: Path, on_event=lambda event: None, live_rate_hz: float = 25.0) -> web.Application:
    """``web_root``: the page's files; ``vendor_root``: uPlot's (npm); ``on_event(Event)``: each POST."""
    app = web.Application(client_max_size=4096)

    def who(request) -> str:
        name = request.headers.get("X-Operator", "").strip()[:64] or "unnamed"
        return f"{name}@{request.remote}"

    def refuse(status: int, reason: str):
        return web.json_response({"ok": False, "reason": reason}, status=status)

    def read_allowed(request) -> bool:
        return not reads_need_token or access.bearer_ok(request.headers.get("Authorization"), token)

    async def index(request):
        return web.FileResponse(web_root / "index.html", headers={"Cache-Control": "no-store"})

    async def status(request):
        if not read_allowed(request):
            return refuse(401, "this panel needs its token for every request: give it as 'Authorization: Bearer <token>'")
        return web.json_response(view.status())

    async def post(request):
        kind = request.match_info["kind"]
        if kind not in ACTIONS + VALUES + ("record",):
            raise web.HTTPNotFound()
        try:
            if not access.same_origin(request.headers.get("Origin"), request.host):
                return refuse(403, f"requests from another page ({request.headers.get('Origin')}) are refused")
            if not access.bearer_ok(request.headers.get("Authorization"), token):
                return refuse(401, "wrong or missing token: the panel prints the path of its token file at start")
            if kind in ACTIONS:
                message = await actions.action(kind)
            else:
                try:
                    body = await request.json()
                except (json.JSONDecodeError, UnicodeDecodeError, ValueError):
                    return refuse(400, "the body must be JSON")
                if not isinstance(body, dict):
                    return refuse(400, "the body must be a JSON object")
                if kind in VALUES:
                    x = body.get("value")
                    request[VALUE] = str(x)
                    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                        return refuse(422, f"{kind}: 'value' must be a finite number, got {x!r}")
                    message = await actions.set_value(kind, float(x))
                else:
                    on, name = body.get("on"), body.get("name", "")
                    request[VALUE] = json.dumps({"on": on, "name": name})
                    if not isinstance(on, bool):
                        return refuse(400, "record: 'on' must be true or false")
                    if not isinstance(name, str):
                        return refuse(400, "record: 'name' must be a string (the recorder checks the rest)")
                    message = await actions.record(on, name)
        except web.HTTPException:
            raise
        except Refused as exc:
            return refuse(409, str(exc))
        except Invalid as exc:
            return refuse(422, str(exc))
        except Unavailable as exc:
            return refuse(503, str(exc))
        except Exception as exc:  # noqa: BLE001 - a bug of the panel: answered, logged, an event all the same
            log.exception("POST %s failed", request.path)
            return refuse(500, f"the panel failed: {type(exc).__name__}: {exc} (its log has the details)")
        return web.json_response({"ok": True, "message": message})

    @web.middleware
    async def report(request, handler):
        """Every POST (after its answer) as an operator event, stamped when it arrived."""
        arrived = time.time()
        response = await handler(request)
        if request.method == "POST":
            reason = ""
            body = getattr(response, "text", None)
            try:
                data = json.loads(body) if body else {}
                reason = data.get("reason") or data.get("message") or ""
            except ValueError:
                pass
            kind = request.match_info.get("kind", request.path)
            on_event(Event(arrived, who(request), kind, request.get(VALUE, ""), response.status == 200,
                           response.status, reason))
        return response

    async def live(request):
        if not access.same_origin(request.headers.get("Origin"), request.host):
            return refuse(403, f"a live stream for another page ({request.headers.get('Origin')}) is refused")
        ws = web.WebSocketResponse(heartbeat=5.0, max_msg_size=4096)
        await ws.prepare(request)
        if reads_need_token:
            try:
                msg = await ws.receive(timeout=5.0)
                given = json.loads(msg.data).get("token") if msg.type == WSMsgType.TEXT else None
            except (asyncio.TimeoutError, ValueError, AttributeError):
                given = None
            if not access.token_ok(given, token):
                await ws.close(code=4401, message=b"wrong or missing token")
                return ws
        async def send_frames():
            period = 1.0 / live_rate_hz
            next_t = time.monotonic()
            while not ws.closed:
                st = view.status()
                await ws.send_str(json.dumps({"live": view.live(), "controller_state": st["controller_state"],
                                              "gait": st["gait"]}))
                next_t += period
                delay = next_t - time.monotonic()
                if delay < 0:   # fell behind (a slow client): keep the rate, not the backlog
                    next_t, delay = time.monotonic(), 0.0
                await asyncio.sleep(delay)

        sender = asyncio.create_task(send_frames())
        try:
            async for _ in ws:   # the client's close (and pings) end the stream at once
                pass
        finally:
            sender.cancel()
        return ws

    app.middlewares.append(report)
    app.router.add_get("/", index)
    app.router.add_static("/static/", web_root, show_index=False)
    app.router.add_static("/vendor/", vendor_root, show_index=False)
    app.router.add_get("/api/status", status)
    app.router.add_get("/api/live", live)
    app.router.add_post("/api/{kind}", post)
    return app
