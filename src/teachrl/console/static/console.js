// teachrl console: the page. Plain module, no build step, nothing fetched from elsewhere.
// It talks to the server over one websocket (messages both ways, pictures and push-to-talk
// audio as binary) and a few JSON requests (history, policy); every request carries the token.

const token = document.querySelector('meta[name="teachrl-token"]').content ||
  new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const state = { vocabulary: [], curve: [], socket: null, question: null, controls: {}, talking: false,
  frames: 0, keys: new Map(), audio: null, maxAudio: 15 };

function api(path, options = {}) {
  const headers = { Authorization: `Bearer ${token}`, ...(options.headers || {}) };
  return fetch(path, { ...options, headers }).then(async (r) => {
    const body = await r.json().catch(() => ({}));
    if (!r.ok) throw new Error(body.error || `HTTP ${r.status}`);
    return body;
  });
}

function send(message) {
  if (state.socket && state.socket.readyState === WebSocket.OPEN) {
    state.socket.send(JSON.stringify(message));
    return true;
  }
  showError("not connected; reconnecting");
  return false;
}

function showError(text) {
  $("error").textContent = text || "";
  if (text) setTimeout(() => { if ($("error").textContent === text) $("error").textContent = ""; }, 5000);
}

// -- the websocket -------------------------------------------------------------------------
function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/ws?token=${encodeURIComponent(token)}`);
  socket.binaryType = "blob";
  state.socket = socket;
  socket.onopen = () => { $("connection").textContent = "connected"; $("connection").className = "badge on"; };
  socket.onclose = () => {
    $("connection").textContent = "reconnecting"; $("connection").className = "badge off";
    setTimeout(connect, 1000);  // a reconnecting tab catches up from the hello message
  };
  socket.onmessage = (event) => {
    if (typeof event.data !== "string") { showFrame(event.data); return; }
    handle(JSON.parse(event.data));
  };
}

let frameUrl = null;
function showFrame(blob) {
  const url = URL.createObjectURL(blob);
  $("view").src = url;
  if (frameUrl) URL.revokeObjectURL(frameUrl);
  frameUrl = url;
  state.frames += 1;
  $("view").dataset.frames = String(state.frames);
}

function handle(m) {
  switch (m.type) {
    case "hello":
      state.vocabulary = m.vocabulary; state.curve = m.curve; state.maxAudio = m.max_audio_seconds;
      buildButtons(); showState(m.state); drawCurve(); showRules(m.rules);
      $("timeline").innerHTML = ""; $("heard").innerHTML = "";
      for (const e of m.timeline) (e.type === "heard" ? addHeard : addApplied)(e);
      showQuestion(m.question); loadHistory();
      break;
    case "step": showStep(m); break;
    case "episode":
      if (m.point) { state.curve.push(m.point); drawCurve(); $("episode").textContent = m.point.episode + 1; }
      if (m.rules) showRules(m.rules);
      if (m.point) { updateSuccess(); loadHistory(); }
      break;
    case "episode_start": $("episode").textContent = m.episode + 1; showControls(m); break;
    case "queued": addQueued(m); break;
    case "applied": addApplied(m); break;
    case "heard": addHeard(m); break;
    case "question": showQuestion(m.question); break;
    case "control": showControls(m); break;
    case "demo": showDemo(m); break;
    case "error": showError(m.message); if (m.view) showViewError(m.message); break;
  }
}

// -- what the robot does ---------------------------------------------------------------------
function showState(s) {
  $("session").textContent = `${s.task} on ${s.env}, ${s.condition}` + (s.session_id ? `, session ${s.session_id}` : "");
  $("episode").textContent = s.episode + 1;
  $("stepno").textContent = s.step;
  $("rstate").textContent = s.rstate;
  $("rule").textContent = s.rule;
  $("view").dataset.frame = JSON.stringify(s.frame || {});
  $("demo-status").textContent = `${s.demonstrations} recorded`;
  $("demo-status").dataset.count = s.demonstrations;
  if (s.view_error) showViewError(s.view_error);
  showControls(s); updateSuccess();
}

function showViewError(text) {  // no picture will come: say why where it would be
  $("view").alt = text;
  $("view").title = text;
  $("view").classList.add("failed");
}

function showStep(m) {
  $("stepno").textContent = m.step;
  $("episode").textContent = m.episode + 1;
  $("time").textContent = m.time.toFixed(1);
  $("rstate").textContent = m.next_rstate;
  $("rule").textContent = m.rule || "-";
  $("how").textContent = m.how ? `(${m.how})` : "";
  $("view").dataset.frame = JSON.stringify(m.frame);
  $("view").dataset.step = `${m.episode}:${m.step}`;
}

function updateSuccess() {
  const last = state.curve.slice(-20);
  $("success").textContent = last.length ? `${Math.round(100 * last.filter((p) => p.success).length / last.length)}% of last ${last.length}` : "-";
}

function showControls(c) {
  if (c.running === undefined) return;
  state.controls = c;
  $("run").textContent = c.running ? "stop" : "start";
  $("run").dataset.control = c.running ? "stop" : "start";
  $("pause").textContent = c.paused ? "resume" : "pause";
  $("pause").dataset.control = c.paused ? "resume" : "pause";
  const speed = String(c.speed);
  if (![...$("speed").options].some((o) => o.value === speed)) $("speed").add(new Option(speed, speed));
  $("speed").value = speed;
  document.body.classList.toggle("demo", c.mode === "demo");
}

function showQuestion(q) {
  state.question = q;
  $("question").hidden = !q;
  $("options").innerHTML = "";
  if (!q) return;
  for (const action of q.options) {
    const b = document.createElement("button");
    b.textContent = action; b.dataset.action = action;
    b.onclick = () => send({ type: "answer", question: q.id, action });
    $("options").appendChild(b);
  }
}

function showRules(rules) {
  const body = $("rules").querySelector("tbody");
  body.innerHTML = "";
  for (const r of rules || []) {
    const tr = document.createElement("tr");
    tr.innerHTML = `<td></td><td>${r.q.toFixed(2)}</td>`;
    tr.firstChild.textContent = r.rule;
    body.appendChild(tr);
  }
}

function showDemo(m) {
  if (m.count !== undefined) $("demo-status").textContent = `${m.count} recorded`;
  if (m.event === "step") {
    const kept = $("demo-status").dataset.count || "0";  // the one just kept stays in view
    $("demo-status").textContent = `${kept} recorded; demonstrating: ${m.steps} steps (stop keeps it, undo discards it)`;
    $("demo-status").dataset.steps = m.steps;
    $("view").dataset.frame = JSON.stringify(m.frame);
    $("rstate").textContent = m.rstate; $("rule").textContent = m.last ? `you: ${m.last}` : "-";
  }
  if (m.count !== undefined) $("demo-status").dataset.count = m.count;
  if (m.event === "kept") $("demo-status").textContent = `${m.count} recorded (last: ${m.steps} steps, ${m.success ? "success" : "not finished"})`;
  if (m.event === "save") $("demo-status").textContent = `saved ${m.count} to ${m.saved}`;
  if (m.event === "learn") $("demo-status").textContent = `learned from ${m.learned} (${m.transitions} transitions)`;
  if (m.event === "discarded") $("demo-status").textContent = "demonstration discarded";
}

// -- the timeline ---------------------------------------------------------------------------
function entry(list, li) {
  list.prepend(li);
  while (list.children.length > 200) list.lastChild.remove();
}

function addQueued(m) {
  const li = document.createElement("li");
  li.dataset.outcome = "queued"; li.dataset.id = m.id;
  li.textContent = `'${m.text}' (${m.input}) → ${m.meaning}…`;
  entry($("timeline"), li);
}

function addApplied(m) {
  let li = m.id != null ? $("timeline").querySelector(`li[data-id="${m.id}"]`) : null;
  if (!li) { li = document.createElement("li"); entry($("timeline"), li); }
  li.dataset.outcome = m.outcome; if (m.id != null) li.dataset.id = m.id;
  let what = m.outcome;
  if (m.outcome === "reward") { what = `reward ${m.reward >= 0 ? "+" : ""}${m.reward.toFixed(1)} over ${m.credited} steps`; li.classList.toggle("negative", m.reward < 0); }
  if (m.outcome === "command") what = `command ${m.command}`;
  if (m.outcome === "answer") what = `answered ${m.command}`;
  if (m.outcome === "refused") what = `refused: ${m.command} cannot apply here`;
  if (m.outcome === "undone") what = `undone (${m.reward >= 0 ? "+" : ""}${m.reward.toFixed(1)})`;
  if (m.outcome === "demonstrated") what = `demonstrated ${m.command}`;
  if (m.outcome === "kept") what = "demonstration kept";
  if (m.outcome === "discarded") what = "demonstration discarded";
  if (m.outcome === "ignored") what = "ignored: not a step of a demonstration";
  const at = m.demo ? `demo:${m.step}` : `${m.episode + 1}:${m.step}`;
  li.textContent = `${at} '${m.text}' (${m.input}) → ${what}`;
}

function addHeard(m) {
  const li = document.createElement("li");
  const conf = `${Math.round(100 * m.confidence)}%`;
  li.textContent = m.accepted ? `heard '${m.text}' (${conf} sure)` : `not accepted: '${m.best || "?"}' (${conf} sure)`;
  li.classList.toggle("rejected", !m.accepted);
  li.dataset.accepted = m.accepted ? "1" : "0";
  entry($("heard"), li);
}

// -- the learning curve -----------------------------------------------------------------------
function drawCurve() {
  const c = $("curve"), g = c.getContext("2d"), W = c.width, H = c.height, pad = 30;
  g.clearRect(0, 0, W, H);
  g.strokeStyle = "#ccd"; g.fillStyle = "#56607a"; g.font = "11px sans-serif";
  g.strokeRect(pad, 6, W - pad - 8, H - pad - 6);
  const pts = state.curve;
  if (!pts.length) { g.fillText("no episode yet", pad + 10, H / 2); return; }
  const tMax = Math.max(pts[pts.length - 1].robot_time, 1);
  const rewards = pts.map((p) => p.reward), rMin = Math.min(0, ...rewards), rMax = Math.max(1, ...rewards);
  const x = (t) => pad + (W - pad - 8) * t / tMax;
  const y01 = (v) => 6 + (H - pad - 6) * (1 - v);
  g.fillText("100%", 0, 14); g.fillText("0", 18, H - pad); g.fillText(`robot time ${tMax.toFixed(0)} s`, W - 130, H - 8);
  g.strokeStyle = "#2f6fd0"; g.beginPath();
  pts.forEach((p, i) => { const yy = y01((p.reward - rMin) / (rMax - rMin)); i ? g.lineTo(x(p.robot_time), yy) : g.moveTo(x(p.robot_time), yy); });
  g.stroke();
  g.strokeStyle = "#2e9d57"; g.lineWidth = 2; g.beginPath();
  pts.forEach((p, i) => {
    const window = pts.slice(Math.max(0, i - 9), i + 1);
    const yy = y01(window.filter((q) => q.success).length / window.length);
    i ? g.lineTo(x(p.robot_time), yy) : g.moveTo(x(p.robot_time), yy);
  });
  g.stroke(); g.lineWidth = 1;
}

// -- feedback: buttons, keys, typing ----------------------------------------------------------
function say(text, input) { send({ type: "say", text, input }); }

function buildButtons() {
  for (const id of ["qualifiers", "commands", "controls"]) $(id).innerHTML = "";
  state.keys.clear();
  for (const v of state.vocabulary) {
    const b = document.createElement("button");
    b.dataset.phrase = v.phrase;
    b.textContent = v.phrase;
    if (v.kind === "qualifier") {
      b.className = v.reward >= 0 ? "pos" : "neg";
      b.innerHTML += `<small>${v.reward > 0 ? "+" : ""}${v.reward}</small>`;
    } else b.className = v.kind === "command" ? "cmd" : "ctl";
    if (v.key) { b.innerHTML += `<kbd></kbd>`; b.querySelector("kbd").textContent = v.key; state.keys.set(v.key, v.phrase); }
    b.onclick = () => say(v.phrase, "button");
    $(v.kind === "qualifier" ? "qualifiers" : v.kind === "command" ? "commands" : "controls").appendChild(b);
  }
}

document.addEventListener("keydown", (e) => {
  if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
  if (e.key === "`") { e.preventDefault(); if (!e.repeat) startTalking(); return; }
  if (e.ctrlKey || e.metaKey || e.altKey || e.repeat) return;
  if (state.keys.has(e.key)) { e.preventDefault(); say(e.key, "key"); }
});
document.addEventListener("keyup", (e) => { if (e.key === "`") stopTalking(); });

$("typed").onsubmit = (e) => {
  e.preventDefault();
  const text = $("text").value.trim();
  if (text) say(text, "typed");
  $("text").value = "";
};

for (const id of ["run", "pause", "step"]) $(id).onclick = () => send({ type: "control", action: $(id).dataset.control });
$("speed").onchange = () => send({ type: "control", action: "speed", speed: Number($("speed").value) });
$("download").onclick = async (e) => {
  e.preventDefault();
  const r = await fetch("/api/policy", { headers: { Authorization: `Bearer ${token}` } });
  const blob = await r.blob();
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob); a.download = "policy.json"; a.click();
};
$("demo-record").onclick = () => send({ type: "demos", action: "record" });
$("demo-done").onclick = () => send({ type: "demos", action: "done" });
$("demo-save").onclick = () => send({ type: "demos", action: "save" });
$("demo-learn").onclick = () => send({ type: "demos", action: "learn" });

// -- push-to-talk: the microphone as 16 kHz PCM over the websocket -----------------------------
async function openMicrophone() {
  const stream = await navigator.mediaDevices.getUserMedia({ audio: { channelCount: 1, echoCancellation: false, noiseSuppression: false, autoGainControl: false } });
  const context = new AudioContext({ sampleRate: 16000 });
  const source = context.createMediaStreamSource(stream);
  const processor = context.createScriptProcessor(2048, 1, 1);
  const mute = context.createGain(); mute.gain.value = 0;
  processor.onaudioprocess = (event) => {
    if (!state.talking) return;
    const f = event.inputBuffer.getChannelData(0), pcm = new Int16Array(f.length);
    for (let i = 0; i < f.length; i++) pcm[i] = Math.max(-1, Math.min(1, f[i])) * 32767;
    if (state.socket && state.socket.readyState === WebSocket.OPEN) state.socket.send(pcm.buffer);
    state.sent += pcm.length;
    if (state.sent > state.maxAudio * 16000) stopTalking();
  };
  source.connect(processor); processor.connect(mute); mute.connect(context.destination);
  return { stream, context };
}

async function startTalking() {
  if (state.talking) return;
  try {
    if (!state.audio) state.audio = await openMicrophone();
    await state.audio.context.resume();
  } catch (err) { showError(`no microphone: ${err.message}`); return; }
  if (!send({ type: "ptt", state: "start" })) return;
  state.talking = true; state.sent = 0;
  $("ptt").classList.add("talking"); $("ptt-state").textContent = "listening…";
}

function stopTalking() {
  if (!state.talking) return;
  state.talking = false;
  send({ type: "ptt", state: "end" });
  $("ptt").classList.remove("talking"); $("ptt-state").textContent = `sent ${(state.sent / 16000).toFixed(1)} s`;
}
$("ptt").addEventListener("pointerdown", startTalking);
$("ptt").addEventListener("pointerup", stopTalking);
$("ptt").addEventListener("pointerleave", stopTalking);

// -- history of past sessions ------------------------------------------------------------------
let historyTimer = null;
function loadHistory() {
  clearTimeout(historyTimer);
  historyTimer = setTimeout(async () => {
    try {
      const sessions = await api("/api/sessions");
      $("history").innerHTML = "";
      for (const s of sessions.slice(0, 30)) {
        const li = document.createElement("li");
        const rate = s.success == null ? "-" : `${Math.round(100 * s.success)}%`;
        li.textContent = `#${s.id} ${s.started.replace("T", " ").slice(0, 16)} ${s.command || ""} ${s.condition || ""} · ${s.episodes} episodes, ${rate}, ${s.events} events`;
        li.dataset.session = s.id;
        li.onclick = () => showSession(s.id);
        $("history").appendChild(li);
      }
    } catch (err) { $("history").innerHTML = `<li class="dim">no history (${err.message})</li>`; }
  }, 300);
}

async function showSession(id) {
  const s = await api(`/api/sessions/${id}`);
  const d = $("history-detail");
  const eps = s.episodes.map((e) => (e.success ? "●" : "○")).join("");
  d.innerHTML = `<p><b>session ${s.id}</b> ${s.episodes.length} episodes: <span></span></p><ol></ol>`;
  d.querySelector("span").textContent = eps;
  for (const e of s.events.slice(-50).reverse()) {
    const li = document.createElement("li");
    li.textContent = `${e.episode + 1}:${e.step} '${e.text}' ${e.meaning || "unknown"} ${e.reward ? `(${e.reward.toFixed(1)})` : ""}`;
    d.querySelector("ol").appendChild(li);
  }
}

connect();
