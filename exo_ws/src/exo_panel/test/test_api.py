"""The panel's HTTP API over a stand-in graph (rclpy-free): tokens, origins, the answers 401 / 403
/ 409 / 422, the operator events, the live stream. The graph's side is tests/test_panel.py."""
import asyncio
import json
import os
import stat

import pytest
from aiohttp import WSServerHandshakeError
from aiohttp.test_utils import TestClient, TestServer

from exo_common import contract
from exo_panel import access
from exo_panel.api import Actions, Invalid, Refused, make_app
from exo_panel.files import web_roots
from exo_panel.view import PanelView

TOKEN = "t0ken-for-the-tests-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}", "X-Operator": "therapist"}


class FakeGraph(Actions):
    """Refuses start while its state is FAULT, speed outside 0.4..1.6 (as the node's would)."""

    def __init__(self):
        self.calls, self.state = [], "STANDING"

    async def action(self, name):
        self.calls.append(name)
        if name == "start" and self.state == "FAULT":
            raise Refused("the controller is FAULT: walking starts from STANDING (reset first)")
        return f"{name} done"

    async def set_value(self, name, value):
        self.calls.append((name, value))
        if name == "speed" and not 0.4 <= value <= 1.6:
            raise Invalid(f"speed {value:g} m/s is outside the model node's range 0.4..1.6 m/s")
        return "ok"

    async def record(self, on, name):
        self.calls.append(("record", on, name))
        if name == "crash":
            raise KeyError("a bug")
        return "recording"


def serve(test, reads_need_token=False):
    """Run ``test(client, graph, events, view)`` against a fresh app on a free port."""
    async def main():
        graph, events, view = FakeGraph(), [], PanelView()
        web, vendor = web_roots()
        app = make_app(view, graph, TOKEN, reads_need_token=reads_need_token, web_root=web, vendor_root=vendor,
                       on_event=events.append, live_rate_hz=50.0)
        async with TestClient(TestServer(app)) as client:
            await test(client, graph, events, view)
    asyncio.run(main())


def test_control_needs_the_token_and_reports_every_try():
    async def t(client, graph, events, view):
        r = await client.post("/api/estop")
        assert r.status == 401 and "token" in (await r.json())["reason"]
        r = await client.post("/api/estop", headers={"Authorization": "Bearer wrong"})
        assert r.status == 401
        assert graph.calls == []                       # nothing reached the graph
        r = await client.post("/api/estop", headers=AUTH)
        assert r.status == 200 and (await r.json())["message"] == "estop done"
        assert graph.calls == ["estop"]
        assert [(e.action, e.accepted, e.status) for e in events] == [("estop", False, 401), ("estop", False, 401),
                                                                        ("estop", True, 200)]
        assert events[-1].who.startswith("therapist@")
    serve(t)


def test_refusals_carry_the_graphs_reason():
    async def t(client, graph, events, view):
        graph.state = "FAULT"
        r = await client.post("/api/start", headers=AUTH)
        assert r.status == 409 and "FAULT" in (await r.json())["reason"]
        r = await client.post("/api/speed", headers=AUTH, json={"value": 5.0})
        assert r.status == 422 and "0.4..1.6" in (await r.json())["reason"]
        for bad in ({"value": "fast"}, {"value": float("nan")}, {"value": True}, {}):
            body = json.dumps(bad) if bad.get("value") == bad.get("value") else '{"value": NaN}'
            r = await client.post("/api/assist", headers={**AUTH, "Content-Type": "application/json"}, data=body)
            assert r.status == 422, bad
        r = await client.post("/api/assist", headers=AUTH, data="not json")
        assert r.status == 400
        r = await client.post("/api/assist", headers=AUTH, json={"value": 0.5})
        assert r.status == 200 and graph.calls[-1] == ("assist", 0.5)
        r = await client.post("/api/record", headers=AUTH, json={"on": "yes"})
        assert r.status == 400
        r = await client.post("/api/record", headers=AUTH, json={"on": True, "name": "walk_1"})
        assert r.status == 200 and graph.calls[-1] == ("record", True, "walk_1")
        refused = [e for e in events if not e.accepted]
        assert refused[0].reason.startswith("the controller is FAULT") and refused[1].value == "5.0"
    serve(t)


def test_another_origin_is_refused():
    async def t(client, graph, events, view):
        r = await client.post("/api/estop", headers={**AUTH, "Origin": "http://evil.example"})
        assert r.status == 403 and graph.calls == []
        own = f"http://{client.server.host}:{client.server.port}"
        r = await client.post("/api/estop", headers={**AUTH, "Origin": own})
        assert r.status == 200
        with pytest.raises(WSServerHandshakeError) as exc:
            await client.ws_connect("/api/live", headers={"Origin": "http://evil.example"})
        assert exc.value.status == 403
    serve(t)


def test_reads_need_the_token_beyond_loopback():
    async def t(client, graph, events, view):
        assert (await client.get("/api/status")).status == 401
        r = await client.get("/api/status", headers=AUTH)
        assert r.status == 200 and set(await r.json()) >= {"controller_state", "gait", "modules", "faults", "recording"}
        ws = await client.ws_connect("/api/live")
        await ws.send_str(json.dumps({"token": "wrong"}))
        msg = await ws.receive(timeout=5)
        assert ws.closed and ws.close_code == 4401, msg
        ws = await client.ws_connect("/api/live")
        await ws.send_str(json.dumps({"token": TOKEN}))
        frame = json.loads((await ws.receive(timeout=5)).data)
        assert frame["controller_state"] == "UNKNOWN"
        await ws.close()
    serve(t, reads_need_token=True)


def test_live_stream_rate_and_content():
    async def t(client, graph, events, view):
        view.on_status(contract.CONTROLLER_STATUS, 0, "walking", {"state": "WALKING", "reason": ""})
        view.on_joint_states(1000.0, [0.1, -0.2, 0.3, -0.4], [1.0, 2.0, 3.0, 4.0])
        ws = await client.ws_connect("/api/live")
        loop = asyncio.get_running_loop()
        t0, frames = loop.time(), []
        while loop.time() - t0 < 1.0:
            frames.append(json.loads((await ws.receive(timeout=5)).data))
        await ws.close()
        assert len(frames) >= 40          # 50 Hz asked (>= 20 Hz is the panel's floor)
        f = frames[-1]
        assert f["controller_state"] == "WALKING"
        assert f["live"]["q_deg"][1] == pytest.approx(-11.459, abs=1e-3) and f["live"]["tau_Nm"] == [1, 2, 3, 4]
        assert f["live"]["q_ref_deg"] is None   # no reference chunk yet
    serve(t)


def test_the_page_and_its_chart_library_are_served():
    async def t(client, graph, events, view):
        page = await (await client.get("/")).text()
        assert 'id="btn-estop"' in page and "/vendor/uPlot.iife.min.js" in page
        r = await client.get("/vendor/uPlot.iife.min.js")
        assert r.status == 200 and "uPlot" in await r.text()
        assert (await client.get("/static/panel.js")).status == 200
    serve(t)


def test_token_file_is_made_once_and_private(tmp_path):
    path = tmp_path / "cfg" / "token"
    token, created = access.load_or_create_token(path)
    assert created and len(token) >= 32
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert access.load_or_create_token(path) == (token, False)
    os.chmod(path, 0o644)
    with pytest.raises(access.AccessError, match="chmod 600"):
        access.load_or_create_token(path)


def test_origin_and_loopback_rules():
    assert access.same_origin(None, "127.0.0.1:8080")
    assert access.same_origin("http://127.0.0.1:8080", "127.0.0.1:8080")
    assert not access.same_origin("http://127.0.0.1:8081", "127.0.0.1:8080")
    assert not access.same_origin("null", "127.0.0.1:8080")
    assert access.is_loopback("127.0.0.1") and access.is_loopback("::1") and access.is_loopback("localhost")
    assert not access.is_loopback("0.0.0.0") and not access.is_loopback("192.168.1.20")


def test_a_failure_of_the_panel_is_answered_and_reported():
    async def t(client, graph, events, view):
        r = await client.post("/api/record", headers=AUTH, json={"on": True, "name": "crash"})
        assert r.status == 500 and "KeyError" in (await r.json())["reason"]
        assert events[-1].status == 500 and not events[-1].accepted
    serve(t)
