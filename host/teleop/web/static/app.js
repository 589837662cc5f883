// The teleoperation page: camera feeds (one websocket each, JPEG frames), the robot's
// status and the pedal keys over the control websocket, the e-stop, the latencies.
"use strict";

const PING_MS = 200;        // ping (and re-send the held keys) this often: the server drops
                            // a silent pilot's keys after 1 s, and a key not re-sent after 0.6 s
const OFFSET_SAMPLES = 20;  // the server clock's offset from the pings of least round trip
const PEDAL_KEYS = new Set(["w", "s", "a", "d", "tab", "p", "space"]);
const ESTOP_KEYS = new Set(["escape", "x"]);

const $ = (id) => document.getElementById(id);
const page = {
  ws: null,
  token: "",
  pilot: false,
  held: new Set(),        // the pedal keys held on this page (keyboard or buttons)
  pings: new Map(),       // ping id -> performance.now() at sending
  nextPing: 1,
  clock: [],              // recent {rtt, offset} samples, s
  cameras: new Map(),     // name -> {img, age, frames, t}
  status: null,
};

function log(text, bad = false) {
  const item = document.createElement("li");
  item.textContent = `${new Date().toLocaleTimeString()}  ${text}`;
  if (bad) item.className = "bad";
  const list = $("log");
  list.prepend(item);
  while (list.children.length > 30) list.lastChild.remove();
}

function send(message) {
  if (page.ws && page.ws.readyState === WebSocket.OPEN) {
    page.ws.send(JSON.stringify(message));
    return true;
  }
  return false;
}

function nowS() { return performance.now() / 1000; }

// The server's clock minus this page's, from the ping of smallest round trip lately.
function serverOffset() {
  if (!page.clock.length) return null;
  return page.clock.reduce((a, b) => (b.rtt < a.rtt ? b : a)).offset;
}

// -- the control websocket -----------------------------------------------------------
function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  page.ws = ws;
  ws.onopen = () => {
    setPill("link", "connected", "ok");
    if (page.token) send({ type: "hello", token: page.token });
  };
  ws.onclose = () => {
    setPill("link", "disconnected", "bad");
    setPilot(false);
    setTimeout(connect, 1000);
  };
  ws.onmessage = (event) => receive(JSON.parse(event.data));
}

function receive(message) {
  switch (message.type) {
    case "status": showStatus(message); break;
    case "pong": {
      const sent = page.pings.get(message.id);
      page.pings.delete(message.id);
      if (sent === undefined) break;
      const back = performance.now();
      const rtt = (back - sent) / 1000;
      page.clock.push({ rtt, offset: message.server_t - (sent + back) / 2000 });
      if (page.clock.length > OFFSET_SAMPLES) page.clock.shift();
      $("latency").textContent = `rtt ${(rtt * 1000).toFixed(1)} ms`;
      $("latency").dataset.rttMs = (rtt * 1000).toFixed(2);
      break;
    }
    case "auth":
      if (!message.ok) {
        log("token refused", true);
        page.token = "";
        sessionStorage.removeItem("aha-token");
      }
      break;
    case "control":
      setPilot(message.pilot);
      log(message.why, !message.pilot);
      break;
    case "estopped":
      log(message.failed.length ? `e-stop not confirmed by ${message.failed.join(", ")}`
                                : "e-stop sent to every board and the base", true);
      break;
    case "cleared": log("e-stop cleared, torque on"); break;
    case "refused": log(`refused: ${message.what}: ${message.why}`, true); break;
  }
}

function setPill(id, text, kind) {
  const pill = $(id);
  pill.textContent = text;
  pill.className = `pill ${kind || ""}`;
}

function setPilot(pilot) {
  page.pilot = pilot;
  setPill("pilot", pilot ? "in control" : "watching", pilot ? "ok" : "");
  if (!pilot) releaseAll();
}

function ping() {
  const id = page.nextPing++;
  page.pings.set(id, performance.now());
  if (page.pings.size > 50) page.pings.delete(page.pings.keys().next().value);
  send({ type: "ping", id, t: nowS() });
  if (page.pilot) for (const key of page.held) send({ type: "key", key, down: true });
}

// -- keys and pedal buttons ----------------------------------------------------------
function keyName(event) {
  if (event.key === " ") return "space";
  return event.key.toLowerCase();
}

function estop() {
  if (!send({ type: "estop" })) {
    fetch("/api/estop", { method: "POST" }).then(() => log("e-stop sent over HTTP", true));
  }
  releaseAll();
}

function press(key) {
  if (page.held.has(key)) return;
  page.held.add(key);
  send({ type: "key", key, down: true });
  showHeld();
}

function release(key) {
  if (!page.held.delete(key)) return;
  send({ type: "key", key, down: false });
  showHeld();
}

function releaseAll() {
  for (const key of [...page.held]) release(key);
}

function showHeld() {
  for (const button of document.querySelectorAll(".pedal")) {
    button.classList.toggle("held", page.held.has(button.dataset.key));
  }
}

document.addEventListener("keydown", (event) => {
  if (event.target instanceof HTMLInputElement) return;
  const key = keyName(event);
  if (ESTOP_KEYS.has(key)) { event.preventDefault(); estop(); return; }
  if (!PEDAL_KEYS.has(key)) return;
  event.preventDefault();  // tab would move the focus, space would press a button
  press(key);
});
document.addEventListener("keyup", (event) => {
  const key = keyName(event);
  if (PEDAL_KEYS.has(key)) { event.preventDefault(); release(key); }
});
window.addEventListener("blur", releaseAll);  // a key released in another window is not seen

for (const button of document.querySelectorAll(".pedal")) {
  const key = button.dataset.key;
  button.addEventListener("pointerdown", (event) => {
    event.preventDefault();
    button.setPointerCapture(event.pointerId);
    press(key);
  });
  for (const end of ["pointerup", "pointercancel", "lostpointercapture"]) {
    button.addEventListener(end, () => release(key));
  }
}

$("estop").addEventListener("click", estop);
$("clear").addEventListener("click", () => send({ type: "clear" }));
$("token-form").addEventListener("submit", (event) => {
  event.preventDefault();
  page.token = $("token").value.trim();
  $("token").value = "";
  sessionStorage.setItem("aha-token", page.token);
  $("token").blur();
  send({ type: "hello", token: page.token });
});

// -- cameras -------------------------------------------------------------------------
function addCamera(name, main) {
  const figure = document.createElement("figure");
  figure.className = main ? "camera main" : "camera";
  figure.dataset.camera = name;
  const img = document.createElement("img");
  img.id = `cam-${name}`;
  img.alt = `${name} camera`;
  img.dataset.frames = "0";
  const caption = document.createElement("figcaption");
  const label = document.createElement("span");
  label.textContent = name.replace("_", " ");
  const age = document.createElement("span");
  age.className = "age";
  age.id = `age-${name}`;
  age.textContent = "no frame";
  caption.append(label, age);
  figure.append(img, caption);
  $("cameras").append(figure);
  const camera = { img, age, frames: 0, t: null, url: null };
  page.cameras.set(name, camera);
  watch(name, camera);
}

function watch(name, camera) {
  const ws = new WebSocket(`ws://${location.host}/video/${encodeURIComponent(name)}`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => ws.send("next");
  ws.onmessage = (event) => {
    const header = new DataView(event.data, 0, 12);
    const t = header.getFloat64(0, true);
    const url = URL.createObjectURL(new Blob([event.data.slice(12)], { type: "image/jpeg" }));
    camera.img.onload = () => {
      if (camera.url) URL.revokeObjectURL(camera.url);
      camera.url = url;
      camera.t = t;
      camera.frames += 1;
      camera.img.dataset.frames = String(camera.frames);
      const offset = serverOffset();  // the age on arrival, decoded (then it grows on screen)
      if (offset !== null) camera.img.dataset.arrivalAgeMs = ((nowS() + offset - t) * 1000).toFixed(1);
      showAge(camera);
      ws.send("next");
    };
    camera.img.src = url;
  };
  ws.onclose = () => setTimeout(() => watch(name, camera), 1000);
}

// A frame's age on screen: from when the host read it to now, on the server's clock.
function showAge(camera) {
  const offset = serverOffset();
  if (camera.t === null || offset === null) return;
  const age = nowS() + offset - camera.t;
  camera.age.textContent = `${Math.max(0, age * 1000).toFixed(0)} ms old`;
  camera.age.dataset.ageMs = (age * 1000).toFixed(1);
  camera.age.classList.toggle("stale", age > 0.5);
}

// -- status --------------------------------------------------------------------------
function degOrMm(value, kind) {
  if (value === null || value === undefined) return "–";
  const shown = kind === "prismatic" ? value * 1000 : value * 180 / Math.PI;
  const text = (Math.abs(shown) < 0.05 ? 0 : shown).toFixed(1);  // no "-0.0"
  return kind === "prismatic" ? `${text} mm` : `${text}°`;
}

function cell(row, text, className) {
  const td = row.insertCell();
  td.textContent = text;
  if (className) td.className = className;
  return td;
}

function showStatus(s) {
  page.status = s;
  if (!page.cameras.size) {
    Object.keys(s.cameras).forEach((name, k) => addCamera(name, k === 0));
  }
  if (s.pilot !== page.pilot) setPilot(s.pilot);
  $("mode").textContent = s.mode;
  $("precise").textContent = s.precise ? "on" : "off";
  $("dead-man").textContent = s.dead_man ? "held" : "released";
  for (const span of document.querySelectorAll(".pedal span")) {
    span.textContent = span.dataset[s.mode] || span.textContent;
  }
  const arms = $("arms").tBodies[0];
  arms.replaceChildren();
  for (const side of Object.keys(s.grippers)) {
    const row = arms.insertRow();
    const arm = s.arms[side];
    cell(row, side);
    const tracking = !s.tracker ? "no tracker: holding"
      : !arm ? "–" : arm.note ? `${arm.status} (${arm.note})` : arm.status;
    cell(row, tracking).dataset.status = arm ? arm.status : "";
    cell(row, `${Math.round(s.grippers[side] * 100)} % closed`, "num");
  }
  showRobot(s);
  const robot = s.robot;
  const stopped = s.estopped || (robot && robot.any_estopped);
  const banner = $("banner");
  const warning = s.error || s.tracker_error;
  banner.hidden = !stopped && !warning;
  banner.className = stopped ? "" : "warn";
  banner.textContent = stopped
    ? (robot && robot.all_stopped ? "E-STOPPED: every board and the base" : "E-STOP sent")
      + " (clear with the token)"
    : warning || "";
  for (const camera of page.cameras.values()) showAge(camera);
}

function boardTable(board) {
  const card = document.createElement("div");
  card.className = board.estopped ? "board estopped" : "board";
  card.dataset.board = board.name;
  card.dataset.estopped = String(board.estopped);
  const title = document.createElement("h3");
  title.textContent = `${board.name} `;
  const flags = document.createElement("span");
  flags.textContent = board.flags.join(", ") || "ok";
  title.append(flags);
  const table = document.createElement("table");
  const head = table.createTHead().insertRow();
  for (const name of ["joint", "position", "target", "torque", "faults"]) {
    const th = document.createElement("th");
    th.textContent = name;
    head.append(th);
  }
  const body = table.createTBody();
  for (const joint of board.joints) {
    const row = body.insertRow();
    row.id = `joint-${joint.name}`;
    row.dataset.q = String(joint.q);
    cell(row, joint.name);
    cell(row, degOrMm(joint.q, joint.kind), "num");
    cell(row, degOrMm(joint.target, joint.kind), "num");
    cell(row, joint.torque ? "on" : "off");
    cell(row, joint.faults.join(", ") || "–", joint.faults.length ? "fault" : "");
  }
  card.append(title, table);
  return card;
}

function showRobot(s) {
  const robot = s.robot;
  const boards = $("boards");
  const state = $("robot-state");
  if (!robot) { state.textContent = "no status yet"; return; }
  const stopped = robot.all_stopped;
  state.textContent = stopped ? "all e-stopped" : robot.any_estopped ? "e-stop" : "running";
  state.className = `tag ${robot.any_estopped ? "stop" : "ok"}`;
  state.dataset.allStopped = String(stopped);
  const cards = robot.boards.map(boardTable);
  for (const [name, why] of Object.entries(robot.problems)) {
    const card = document.createElement("div");
    card.className = "board estopped";
    card.textContent = `${name}: ${why}`;
    cards.push(card);
  }
  boards.replaceChildren(...cards);
  const base = robot.base;
  $("base").textContent = base
    ? `base ${base.estopped ? "e-stopped" : base.enabled ? "enabled" : "not enabled"}`
      + ` · ${base.v.toFixed(2)} m/s · ${base.w.toFixed(2)} rad/s · ${base.distance.toFixed(2)} m`
      + (base.fault ? ` · fault: ${base.fault}` : "")
    : "no base";
  $("base").dataset.distance = base ? String(base.distance) : "";
}

// -- start ---------------------------------------------------------------------------
const fromUrl = new URLSearchParams(location.hash.slice(1)).get("token");
if (fromUrl) {
  sessionStorage.setItem("aha-token", fromUrl);
  history.replaceState(null, "", location.pathname);  // the token leaves the address bar
}
page.token = sessionStorage.getItem("aha-token") || "";
connect();
setInterval(ping, PING_MS);
