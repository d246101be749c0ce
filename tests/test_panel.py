"""The operator panel on the walking graph, used through a real headless browser (Debian's
chromium): the page loads and its plots move, its controls change the graph (checked on
/exo/gait_state and the modules' own torque reports), refusals show their reason, a wrong token
and another origin are refused, every action is on operator_events. Saves docs/panel.png."""
import http.server
import os
import threading
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosbags.highlevel import AnyReader
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

from browser import chromium, free_port
from exo_common import contract
from rig import stamp_s, walking_graph, wait

DOCS = Path(__file__).resolve().parents[1] / "docs"
ESTOP_ZERO_TORQUE_S = 0.1   # the issue's bound: E-STOP clicked -> zero torque in the modules' reports
HELD_S = 0.3    # zero torque is zero when it stays so this long
ZERO_NM = 2.0   # the emulated torque sensors' noise is 0.36 N m RMS (rig.zero_torque_after); walking needs 5-40


@pytest.fixture(scope="module")
def panel(tmp_path_factory):
    d = tmp_path_factory.mktemp("panel")
    port = free_port()
    token_file = d / "token"
    with walking_graph(d / "logs", 140 + os.getpid() % 20, record_to=d / "walk",
                       panel={"port": port, "token_file": token_file}) as (graph, p):
        events = []
        p.node.create_subscription(DiagnosticArray, contract.OPERATOR_EVENTS, lambda m: events.extend(
            {**{kv.key: kv.value for kv in s.values}, "stamp": stamp_s(m.header)} for s in m.status), 50)
        browser = chromium()
        url = f"http://127.0.0.1:{port}/"
        try:
            browser.get(url)   # the token and the operator's name, as the page's dialog stores them
            browser.execute_script("localStorage.setItem('exo_panel_token', arguments[0]);"
                                   "localStorage.setItem('exo_panel_operator', 'test therapist');",
                                   token_file.read_text().strip())
            browser.get(url)
            yield {"browser": browser, "probe": p, "url": url, "port": port, "events": events,
                   "token": token_file.read_text().strip(), "dir": d}
        finally:
            for entry in browser.get_log("browser"):
                print("browser:", entry)
            browser.quit()


def click(b, button: str, value_id: str | None = None, value=None) -> str:
    """Type ``value`` into ``value_id`` (if given), click ``button``; the page's answer line."""
    if value_id is not None:
        field = b.find_element(By.ID, value_id)
        field.clear()
        field.send_keys(str(value))
    before = b.find_element(By.ID, "message").text
    b.find_element(By.ID, button).click()
    WebDriverWait(b, 10).until(lambda d: d.find_element(By.ID, "message").text not in ("", before))
    return b.find_element(By.ID, "message").text


def test_the_page_shows_the_walk_and_its_plots_move(panel):
    b = panel["browser"]
    WebDriverWait(b, 15).until(lambda d: d.find_element(By.ID, "state").text == "WALKING")
    wait(lambda: len(b.find_elements(By.CSS_SELECTOR, "#modules tr")) == 4, 10, "the module table")
    time.sleep(3.0)   # some seconds of live data in the plots
    plots = b.find_element(By.ID, "plots")
    first = plots.screenshot_as_png
    time.sleep(1.0)
    second = plots.screenshot_as_png
    assert first != second, "the plot area did not change in 1 s"
    rows = [r.text for r in b.find_elements(By.CSS_SELECTOR, "#modules tr")]
    assert all("OPERATION ENABLED" in r for r in rows), rows
    DOCS.mkdir(exist_ok=True)
    b.save_screenshot(str(DOCS / "panel.png"))


def test_speed_assist_and_stop_change_the_graph(panel):
    b, p = panel["browser"], panel["probe"]
    assert "outside the model node's range" in click(b, "btn-speed", "speed", 5.0)   # refused with the reason
    assert "from the next stride boundary" in click(b, "btn-speed", "speed", 1.0)
    wait(lambda: p.gait_state.speed_m_s == pytest.approx(1.0), 10, "the gait's speed at 1.0 m/s")
    assert "from the next stride boundary" in click(b, "btn-assist", "assist", 0.5)
    wait(lambda: p.gait_state.assist_ratio == pytest.approx(0.5), 10, "the assist ratio at 0.5")
    assert "stopping at the next stride boundary" in click(b, "btn-stop")
    wait(lambda: not p.gait_state.walking, 15, "the walk to ramp out")
    wait(lambda: p.controller() == "STANDING", 5, "the controller STANDING")
    events = panel["events"]
    wait(lambda: len(events) >= 4, 5, "the operator events")
    speed = [e for e in events if e["action"] == "speed"]
    assert speed[0]["accepted"] == "false" and "outside" in speed[0]["reason"] and speed[0]["http_status"] == "422"
    assert speed[1]["accepted"] == "true" and speed[1]["who"].startswith("test therapist@127.0.0.1")


def test_a_wrong_token_and_another_origin_are_refused(panel):
    b, p, port = panel["browser"], panel["probe"], panel["port"]
    b.execute_script("localStorage.setItem('exo_panel_token', 'not-the-token');")
    b.get(panel["url"])
    text = click(b, "btn-enable")
    assert "wrong or missing token" in text
    assert b.find_element(By.ID, "token-dialog").get_attribute("open") is not None   # the page asks for it
    b.execute_script("localStorage.setItem('exo_panel_token', arguments[0]);", panel["token"])
    # another page (another origin: a server on another port) tries the panel's E-STOP and live stream
    site = panel["dir"] / "site"
    site.mkdir()
    (site / "index.html").write_text("<html><body>another page</body></html>")
    handler = lambda *a, **kw: http.server.SimpleHTTPRequestHandler(*a, directory=str(site), **kw)  # noqa: E731
    other = http.server.ThreadingHTTPServer(("127.0.0.1", free_port()), handler)
    threading.Thread(target=other.serve_forever, daemon=True).start()
    n_events = len(panel["events"])
    try:
        b.get(f"http://127.0.0.1:{other.server_address[1]}/")
        post = b.execute_async_script("""
            const done = arguments[arguments.length - 1];
            fetch(arguments[0], {method: "POST", mode: "no-cors", body: "{}"})
              .then(() => done("sent"), (e) => done("failed: " + e));""", f"http://127.0.0.1:{port}/api/estop")
        live = b.execute_async_script("""
            const done = arguments[arguments.length - 1];
            const ws = new WebSocket(arguments[0]);
            ws.onopen = () => done("open");
            ws.onclose = (ev) => done("closed " + ev.code);""", f"ws://127.0.0.1:{port}/api/live")
    finally:
        other.shutdown()
    assert post == "sent" and live.startswith("closed"), (post, live)
    wait(lambda: len(panel["events"]) > n_events, 5, "the refused POST's operator event")
    refused = panel["events"][n_events]
    assert refused["action"] == "estop" and refused["http_status"] == "403" and refused["accepted"] == "false"
    time.sleep(0.5)
    assert p.controller() == "STANDING"   # the other page changed nothing
    b.get(panel["url"])


def module_torques(bag: Path):
    """(stamp s, module torques N m) of /exo/motor_states in a closed bag, in stamp order."""
    with AnyReader([bag]) as r:
        conns = [c for c in r.connections if c.topic == contract.resolve(contract.MOTOR_STATES)]
        rows = [(stamp_s(m.header), list(m.effort)) for m in
                (r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns))]
    return sorted(rows)


def test_estop_stops_the_motors_within_100_ms_and_recording_stops_and_starts(panel):
    """E-STOP clicked (the click event's own time in the page) -> the modules' own torque reports at
    zero (within ZERO_NM from then on), read from the walk's bag after "Stop recording" closed it
    (a probe in this process may fall behind; the recorder loses no message). Then "Start
    recording" opens a named bag beside it."""
    b, p = panel["browser"], panel["probe"]
    wait(lambda: p.controller() in ("STANDING", "WALKING"), 10, "the controller STANDING or WALKING")
    if not p.gait_state.walking:
        assert "walking at" in click(b, "btn-start")
    wait(lambda: p.gait_state.walking and p.gait_state.blend >= 1.0, 20, "the walk to ramp in again")
    button = b.find_element(By.ID, "btn-estop")
    t = time.time()
    button.click()
    t_click = b.execute_script("return window.lastAction.t_click")   # the click as the page got it
    WebDriverWait(b, 10).until(lambda d: d.find_element(By.ID, "state").text == "ESTOP")
    wait(lambda: p.controller() == "ESTOP", 5, "the controller in ESTOP")
    wait(lambda: not p.gait_state.walking, 15, "the walk stopped by the E-STOP")
    assert "closed" in click(b, "btn-rec-stop")
    rows = [(s, tau) for s, tau in module_torques(panel["dir"] / "walk") if s > t_click]
    zero = [all(abs(x) < ZERO_NM for x in tau) for _, tau in rows]
    # the first report from which the torques stay at zero for HELD_S (a walk crosses zero now and then)
    first = next((s for k, (s, _) in enumerate(rows)
                  if all(z for (s2, _), z in zip(rows[k:], zero[k:]) if s2 - s <= HELD_S)), None)
    assert first is not None and rows[-1][0] - first >= HELD_S, f"torques not held at zero: {rows[-3:]}"
    t_panel = next(e["stamp"] for e in panel["events"] if e["action"] == "estop" and e["accepted"] == "true")
    print(f"E-STOP clicked -> zero torque in the modules' reports: {1000 * (first - t_click):.0f} ms "
          f"(click -> the panel {1000 * (t_panel - t_click):.0f} ms, the panel -> zero torque "
          f"{1000 * (first - t_panel):.0f} ms; torques at the click {[round(x, 1) for x in rows[0][1]]} N m; "
          f"Selenium's click call -> the page's click event {1000 * (t_click - t):.0f} ms, test equipment)")
    assert first - t_click < ESTOP_ZERO_TORQUE_S, f"{1000 * (first - t_click):.0f} ms"
    assert "recording to" in click(b, "btn-rec-start", "rec-name", "after_estop")
    wait(lambda: (panel["dir"] / "after_estop").is_dir(), 5, "the named bag")
    WebDriverWait(b, 10).until(lambda d: "after_estop" in d.find_element(By.ID, "recording").text)
    assert "refused" not in click(b, "btn-reset")
    wait(lambda: p.controller() == "DISABLED", 5, "the controller reset")
    # enabled after the E-STOP, the modules it quick-stopped are enabled again: no STANDING
    # controller over limp legs (found: they stayed QUICK STOP ACTIVE under a STANDING controller)
    assert "refused" not in click(b, "btn-enable")
    wait(lambda: p.controller() == "STANDING", 10, "STANDING after reset and enable")
    wait(lambda: all(p.value(contract.driver_status(m), "cia402") == "OPERATION ENABLED" for m in contract.MOTORS),
         5, "the modules enabled again after the E-STOP")
