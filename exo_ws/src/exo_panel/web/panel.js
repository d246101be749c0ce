// The operator panel's page: status every 0.5 s (GET /api/status), the live plots from the
// WebSocket /api/live (uPlot, the last 10 s), the controls as POSTs with the bearer token.
"use strict";

const WINDOW_S = 10;
const JOINTS = ["left_hip", "left_knee", "right_hip", "right_knee"];
const store = window.localStorage;
let token = store.getItem("exo_panel_token") || "";
let operator = store.getItem("exo_panel_operator") || "";
const $ = (id) => document.getElementById(id);

function askToken() {
  const dlg = $("token-dialog");
  if (!dlg.open) dlg.showModal();
}
$("token-form").addEventListener("submit", () => {
  token = $("token-input").value.trim();
  operator = $("operator-input").value.trim();
  store.setItem("exo_panel_token", token);
  store.setItem("exo_panel_operator", operator);
  connectLive();
});

function headers() {
  const h = { "Content-Type": "application/json", "X-Operator": operator };
  if (token) h["Authorization"] = "Bearer " + token;
  return h;
}

function say(text, ok) {
  const m = $("message");
  m.textContent = text;
  m.className = "message " + (ok ? "ok" : "refused");
}

let lastEvent = null;   // the click being handled: its time is the input's, before any queueing in the page
async function post(path, body) {
  // when the person clicked and when this handler ran, s since the epoch (the tests read it)
  window.lastAction = { path: path, t_handler: Date.now() / 1000,
                        t_click: lastEvent ? (performance.timeOrigin + lastEvent.timeStamp) / 1000 : null };
  let r;
  try {
    r = await fetch("/api/" + path, { method: "POST", headers: headers(), body: JSON.stringify(body || {}) });
  } catch (e) {
    say(path + ": the panel does not answer (" + e + ")", false);
    return;
  }
  const data = await r.json().catch(() => ({}));
  if (r.status === 401) askToken();
  say(path + ": " + (data.message || data.reason || r.statusText), r.ok);
}

const clicks = {
  "btn-enable": () => post("enable"), "btn-disable": () => post("disable"),
  "btn-start": () => post("start"), "btn-stop": () => post("stop"),
  "btn-reset": () => post("reset"), "btn-recover": () => post("recover"),
  "btn-estop": () => post("estop"),
  "btn-speed": () => post("speed", { value: Number($("speed").value) }),
  "btn-assist": () => post("assist", { value: Number($("assist").value) }),
  "btn-rec-start": () => post("record", { on: true, name: $("rec-name").value.trim() }),
  "btn-rec-stop": () => post("record", { on: false, name: "" }),
};
for (const [id, fn] of Object.entries(clicks)) $(id).addEventListener("click", (ev) => { lastEvent = ev; fn(); });

function fmt(x, digits, unit) { return x === null || x === undefined ? "-" : x.toFixed(digits) + (unit || ""); }

function showStatus(s) {
  const st = $("state");
  st.textContent = s.controller_state;
  st.className = "state " + s.controller_state;
  // a reason is news only when the controller is not where it should be
  const bad = ["FAULT", "ESTOP", "UNKNOWN"].includes(s.controller_state);
  $("reason").textContent = s.faults.length ? s.faults.join("; ") : (bad ? s.controller_reason : "");
  const g = s.gait;
  $("gait").textContent = g ? `gait: ${g.walking ? "walking" : "standing"}, ${fmt(g.speed, 2, " m/s")}, ` +
    `assist ${fmt(g.assist, 2)}, phase ${fmt(g.phase, 2)}, strides ${g.strides}` : "gait: no model";
  const r = s.recording;
  $("recording").textContent = r.on ? `recording ${r.bag.split("/").pop()} ${fmt(r.duration_s, 0, " s")}, ` +
    `${r.messages} messages` : "not recording" + (r.message ? ` (${r.message})` : "");
  const body = $("modules");
  while (body.rows.length > s.modules.length) body.deleteRow(-1);
  s.modules.forEach((m, i) => {   // cells updated in place: no flicker, rows stay the same elements
    const tr = body.rows[i] || body.insertRow();
    tr.className = m.fault ? "fault" : "";
    const cells = [m.name, m.cia402, fmt(m.temperature_C, 1, " °C"), fmt(m.torque_Nm, 1, " N m"), m.fault];
    cells.forEach((v, k) => { (tr.cells[k] || tr.insertCell()).textContent = v; });
  });
  $("buses").textContent = s.buses.map((b) => `bus ${b.channel}: load ${fmt(b.load === null ? null : 100 * b.load, 1, " %")}`).join("   ");
}

async function pollStatus() {
  try {
    const r = await fetch("/api/status", { headers: headers() });
    if (r.status === 401) askToken();
    else if (r.ok) showStatus(await r.json());
  } catch (e) { /* the panel is restarting: the next poll says so */ }
  setTimeout(pollStatus, 500);
}

// ---------------------------------------------------------------- live plots (uPlot)
const series = { t: [], q: JOINTS.map(() => []), qr: JOINTS.map(() => []), tau: JOINTS.map(() => []), ff: JOINTS.map(() => []) };
const plots = [];
function makePlots() {
  const width = Math.max(300, ($("plots").clientWidth - 30) / 2);
  for (let j = 0; j < JOINTS.length; j++) {
    for (const [kind, unit, names] of [["angle", "deg", ["reference", "measured"]], ["torque", "N m", ["feed-forward", "measured (modules, at the joint)"]]]) {
      const div = document.createElement("div");
      div.className = "plot";
      div.dataset.joint = JOINTS[j];
      div.dataset.kind = kind;
      $("plots").appendChild(div);
      const opts = {
        title: `${JOINTS[j].replace("_", " ")} ${kind} (${unit})`, width: width, height: 170,
        scales: { x: { time: true } },
        series: [{}, { label: names[0], stroke: "#2563eb", width: 2 }, { label: names[1], stroke: "#dc2626", width: 1.5 }],
        axes: [{}, { size: 50 }],
      };
      plots.push({ plot: new uPlot(opts, [[], [], []], div), j: j, kind: kind });
    }
  }
}

function onFrame(f) {
  const live = f.live;
  if (live) {
    const n = series.t.length;
    if (!n || live.t > series.t[n - 1]) {
      series.t.push(live.t);
      for (let j = 0; j < JOINTS.length; j++) {
        series.q[j].push(live.q_deg[j]);
        series.tau[j].push(live.tau_Nm[j]);
        series.qr[j].push(live.q_ref_deg ? live.q_ref_deg[j] : null);
        series.ff[j].push(live.tau_ff_Nm ? live.tau_ff_Nm[j] : null);
      }
      while (series.t.length && series.t[0] < live.t - WINDOW_S) {
        series.t.shift();
        for (const k of ["q", "qr", "tau", "ff"]) for (const a of series[k]) a.shift();
      }
      for (const p of plots) {
        const a = p.kind === "angle" ? [series.qr[p.j], series.q[p.j]] : [series.ff[p.j], series.tau[p.j]];
        p.plot.setData([series.t, a[0], a[1]]);
      }
    }
  }
  if (f.controller_state) {
    const st = $("state");
    st.textContent = f.controller_state;
    st.className = "state " + f.controller_state;
  }
}

let ws = null;
function connectLive() {
  if (ws) ws.close();
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(`${proto}//${location.host}/api/live`);
  ws.onopen = () => { if (token) ws.send(JSON.stringify({ token: token })); };
  ws.onmessage = (ev) => onFrame(JSON.parse(ev.data));
  ws.onclose = (ev) => {
    if (ev.code === 4401) { askToken(); return; }
    setTimeout(connectLive, 1000);   // the panel restarted: reconnect
  };
}

makePlots();
if (!operator) askToken();
pollStatus();
connectLive();
