// The researcher's viewer on the admin's session page: loads the WebAssembly
// client, starts its viewer in #viewer (the participant's own scene, painted
// by Rust from `shared`'s replay of the log) and builds around it the
// controls, the timeline and the agent's mind. The log comes from
// /admin/api/sessions/{id}/log, or for a live session from /live (server-sent
// events). A file of its own, not an inline script: the Content-Security-Policy
// runs scripts from this origin's files only.
//
// For tests and the annotation UI (static/annotate.js):
//   window.sophieViewer = { state, viewer, timeline, onMoment(callback), setMarks(marks) }
//   window.sophieViewerReady = true once the log is loaded and a frame drawn.

const root = document.getElementById("viewer");
const BASE = root?.dataset.base ?? "";
// The viewer's own build of the client (`cargo xtask build-wasm`): the
// participant's game in static/pkg/ carries no viewer.
const CLIENT = `${BASE}/static/pkg-viewer/sophie_viewer.js`;
const SPEEDS = [0.25, 0.5, 1, 2, 4, 8, 16];

/// An element with a class, attributes and children.
function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (key === "class") node.className = value;
    else if (key === "text") node.textContent = value;
    else node.setAttribute(key, value);
  }
  node.append(...children);
  return node;
}

function fmt(x, digits = 3) {
  return typeof x === "number" ? x.toFixed(digits) : "";
}

function signed(x) {
  return (x > 0 ? "+" : "") + x.toFixed(2);
}

function problem(message) {
  let p = document.getElementById("viewer-problem");
  if (!p) {
    p = el("p", { id: "viewer-problem", role: "alert", class: "viewer-problem" });
    root.prepend(p);
  }
  p.textContent = message;
  p.hidden = !message;
}

/// The controls, the timeline and the mind panel around the Rust canvas.
function buildUi(live) {
  const stage = root.querySelector(".viewer-stage");
  const main = el("div", { class: "viewer-main" });
  const layout = el("div", { class: "viewer-layout" }, main);
  root.append(layout);
  if (stage) main.append(stage);

  const play = el("button", { type: "button", id: "viewer-play", text: "Play" });
  const back = el("button", { type: "button", id: "viewer-back", title: "One event back", text: "\u25c0 Event" });
  const forward = el("button", { type: "button", id: "viewer-forward", title: "One event forward", text: "Event \u25b6" });
  const speed = el("select", { id: "viewer-speed", "aria-label": "Speed" });
  for (const s of SPEEDS) {
    const option = el("option", { value: String(s), text: `${s}\u00d7` });
    if (s === 1) option.selected = true;
    speed.append(option);
  }
  const stepInput = el("input", { type: "number", id: "viewer-step-input", min: "0", step: "1", "aria-label": "Step" });
  const stepForm = el("form", { class: "viewer-jump", id: "viewer-step-form" },
    el("label", { for: "viewer-step-input", text: "Step" }), stepInput,
    el("button", { type: "submit", text: "Go" }));
  const trialInput = el("input", { type: "number", id: "viewer-trial-input", min: "1", step: "1", "aria-label": "Trial" });
  const trialForm = el("form", { class: "viewer-jump", id: "viewer-trial-form" },
    el("label", { for: "viewer-trial-input", text: "Trial" }), trialInput,
    el("button", { type: "submit", text: "Go" }));
  const liveButton = el("button", { type: "button", id: "viewer-live", class: "viewer-live", text: "Live" });
  liveButton.hidden = !live;
  const position = el("span", { id: "viewer-position", class: "viewer-position", "aria-live": "polite" });
  const share = el("a", { id: "viewer-share", class: "viewer-share", href: "#", text: "Share this moment" });
  const controls = el("div", { class: "viewer-controls", role: "toolbar", "aria-label": "Replay" },
    back, play, forward, speed, stepForm, trialForm, liveButton, position, share);
  main.append(controls);

  const timeline = el("canvas", { id: "viewer-timeline", class: "viewer-timeline", width: "800", height: "96",
    role: "img", "aria-label": "Timeline of the session: trials, goals, disasters, rewards, guidance and undos; click to go there" });
  const legend = el("p", { class: "viewer-legend" },
    el("span", { class: "lg lg-goal", text: "goal" }), el("span", { class: "lg lg-disaster", text: "disaster" }),
    el("span", { class: "lg lg-pos", text: "reward +" }), el("span", { class: "lg lg-neg", text: "reward \u2212" }),
    el("span", { class: "lg lg-guidance", text: "guidance" }), el("span", { class: "lg lg-undo", text: "undo" }),
    el("span", { class: "lg lg-code", text: "codes" }));
  main.append(timeline, legend);

  const mind = el("aside", { class: "viewer-mind", id: "viewer-mind", "aria-label": "Sophie's mind" },
    el("h2", { text: "Sophie's mind" }),
    el("p", { class: "mind-where", id: "mind-where" }),
    el("h3", { text: "State" }),
    el("p", { class: "mind-state", id: "mind-state" }),
    el("h3", { text: "Next choice: actions and Q" }),
    el("table", { class: "mind-actions", id: "mind-actions" },
      el("thead", {}, el("tr", {}, el("th", { text: "Action" }), el("th", { class: "num", text: "Q" }), el("th", { text: "A*" }))),
      el("tbody")),
    el("h3", { text: "Last choice" }),
    el("p", { class: "mind-choice", id: "mind-choice" }),
    el("h3", { text: "Its cycle" }),
    el("div", { class: "mind-cycle", id: "mind-cycle" }),
    el("p", { class: "mind-guidance", id: "mind-guidance" }));
  layout.append(mind);

  return { play, back, forward, speed, stepForm, stepInput, trialForm, trialInput, liveButton, position, share, timeline, mind };
}

/// The mind panel for one moment.
function showMoment(ui, s) {
  const m = s.moment;
  const byId = (id) => document.getElementById(id);
  ui.position.textContent = s.events
    ? `event ${s.cursor + 1} of ${s.events} \u00b7 step ${s.step} \u00b7 trial ${s.trial} \u00b7 ${s.stage}`
    : "no events yet";
  byId("mind-where").textContent = m ? `After event ${m.index} (${m.event}) at ${(m.t_ms / 1000).toFixed(1)} s` : "";
  byId("mind-state").textContent = m ? m.state : "";
  const body = ui.mind.querySelector("#mind-actions tbody");
  body.replaceChildren(...(m ? m.actions : []).map((a) => {
    const row = el("tr", { class: a.in_a_star ? "in-a-star" : "" },
      el("td", {}, el("code", { text: a.action })),
      el("td", { class: "num", text: fmt(a.q) }),
      el("td", { text: a.in_a_star ? "A*" : "" }));
    return row;
  }));
  const c = m?.choice;
  byId("mind-choice").textContent = c
    ? `Step ${c.step + 1}: ${c.action}, chosen by ${c.chosen_by} (|A*| = ${c.a_star_size}). ${c.why}.`
    : "No action yet.";
  const cycleBox = byId("mind-cycle");
  const cy = m?.cycle;
  if (!cy) {
    cycleBox.replaceChildren(el("p", { text: "No cycle yet." }));
  } else {
    const rewards = cy.rewards.length
      ? cy.rewards.map((r) => signed(r.value) + (r.object ? ` (about the ${r.object})` : "")).join(", ")
      : "none";
    const parts = [
      el("p", { text: `Human rewards: ${rewards}; sum ${fmt(cy.sum, 2)}, H = ${fmt(cy.h, 2)}; environment ${fmt(cy.env_reward, 2)}.` }),
    ];
    if (cy.update) {
      const u = cy.update;
      parts.push(el("p", { class: "mind-update" },
        "Q(", el("code", { text: u.action }), `): ${fmt(u.q_before)} \u2192 ${fmt(u.q_after)} (target ${fmt(u.target)}), `,
        cy.applied ? "made at \u201cSophie is Ready!\u201d" : "at the next choice"));
      parts.push(el("p", { class: "mind-update-state", text: `in ${u.state}` }));
    } else {
      parts.push(el("p", { text: "No Q update (test mode)." }));
    }
    cycleBox.replaceChildren(...parts);
  }
  byId("mind-guidance").textContent = m?.guidance ? `Guidance seen in this cycle: the ${m.guidance}.` : "";
  ui.play.textContent = s.playing && !s.live ? "Pause" : "Play";
  ui.play.setAttribute("aria-pressed", String(s.playing && !s.live));
  ui.liveButton.classList.toggle("is-live", s.live);
  ui.liveButton.setAttribute("aria-pressed", String(s.live));
  ui.speed.value = String(s.speed);
  const id = root.dataset.sessionId;
  ui.share.href = `${BASE}/admin/sessions/${encodeURIComponent(id)}?step=${s.step}`;
}

/// The timeline strip: time on x, trials as bands, events as marks.
function drawTimeline(ui, viewer, marks, extra, s) {
  const canvas = ui.timeline;
  const ratio = Math.min(Math.max(window.devicePixelRatio || 1, 1), 3);
  const cssWidth = canvas.clientWidth || 800;
  const cssHeight = 96;
  if (canvas.width !== Math.round(cssWidth * ratio)) {
    canvas.width = Math.round(cssWidth * ratio);
    canvas.height = Math.round(cssHeight * ratio);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  const w = cssWidth, h = cssHeight, mid = 44, half = 26;
  ctx.clearRect(0, 0, w, h);
  ctx.fillStyle = "#f7f4ee";
  ctx.fillRect(0, 0, w, h);
  const t0 = s.first_t_ms ?? 0;
  const t1 = Math.max((s.end_t_ms ?? 0), t0 + 1);
  const x = (t) => 4 + ((t - t0) / (t1 - t0)) * (w - 8);
  // Trials as alternating bands.
  const starts = marks.filter((m) => m.kind === "trial_start");
  const ready = marks.find((m) => m.kind === "ready");
  starts.forEach((m, i) => {
    const end = i + 1 < starts.length ? starts[i + 1].t_ms : ready ? ready.t_ms : t1;
    ctx.fillStyle = i % 2 ? "#ece6da" : "#f7f4ee";
    ctx.fillRect(x(m.t_ms), 0, Math.max(x(end) - x(m.t_ms), 1), h - 18);
  });
  if (ready) {
    ctx.fillStyle = "#e2e8f0";
    ctx.fillRect(x(ready.t_ms), 0, w - x(ready.t_ms), h - 18);
  }
  ctx.strokeStyle = "#999";
  ctx.lineWidth = 1;
  ctx.beginPath();
  ctx.moveTo(0, mid);
  ctx.lineTo(w, mid);
  ctx.stroke();
  for (const m of marks) {
    const px = x(m.t_ms);
    switch (m.kind) {
      case "reward": {
        const v = m.value;
        ctx.fillStyle = v >= 0 ? "rgba(30,150,60,0.85)" : "rgba(200,30,30,0.85)";
        const len = Math.max(Math.abs(v) * half, 2);
        ctx.fillRect(px - 1, v >= 0 ? mid - len : mid, 2.5, len);
        break;
      }
      case "goal":
      case "disaster":
        ctx.fillStyle = m.kind === "goal" ? "#1e8c3c" : "#be1e1e";
        ctx.beginPath();
        ctx.moveTo(px, 12);
        ctx.lineTo(px - 5, 2);
        ctx.lineTo(px + 5, 2);
        ctx.closePath();
        ctx.fill();
        break;
      case "guidance":
        ctx.strokeStyle = "#286edc";
        ctx.fillStyle = "#286edc";
        ctx.beginPath();
        ctx.arc(px, mid + half + 6, 3, 0, Math.PI * 2);
        if (m.seen) ctx.fill();
        else ctx.stroke();
        break;
      case "undo":
        ctx.fillStyle = "#e08a00";
        ctx.fillRect(px - 3, mid - 3, 6, 6);
        break;
      case "gaze":
        ctx.fillStyle = "rgba(40,110,220,0.25)";
        ctx.fillRect(px, h - 24, 1, 5);
        break;
      case "ready":
      case "test_end":
        ctx.strokeStyle = "#333";
        ctx.beginPath();
        ctx.moveTo(px, 0);
        ctx.lineTo(px, h - 18);
        ctx.stroke();
        break;
      default:
        break;
    }
  }
  // The annotation UI's codes: spans of steps along the bottom.
  ctx.font = "10px system-ui, sans-serif";
  extra.forEach((e, i) => {
    if (e.from === null) return;
    const a = x(e.from), b = Math.max(x(e.to), a + 3);
    ctx.fillStyle = `hsla(${(i * 67) % 360}, 60%, 50%, 0.55)`;
    ctx.fillRect(a, h - 16, b - a, 14);
    ctx.fillStyle = "#222";
    ctx.fillText(e.label, a + 2, h - 5, Math.max(b - a - 2, 30));
  });
  // The cursor.
  if (s.t_ms !== null && s.t_ms !== undefined) {
    ctx.strokeStyle = "#5a2d91";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(x(s.t_ms), 0);
    ctx.lineTo(x(s.t_ms), h);
    ctx.stroke();
  }
  canvas.dataset.marks = String(marks.length);
  canvas.dataset.t0 = String(t0);
  canvas.dataset.t1 = String(t1);
}

async function main() {
  const { default: init, start_viewer } = await import(CLIENT);
  await init();
  const viewer = start_viewer(root);
  const live = root.dataset.live === "true";
  const sessionId = root.dataset.sessionId;
  const wantedStep = root.dataset.step !== undefined && root.dataset.step !== "" ? Number(root.dataset.step) : null;
  const api = `${BASE}/admin/api/sessions/${encodeURIComponent(sessionId)}`;
  const ui = buildUi(live);

  const listeners = [];
  let marks = [];
  let extraMarks = [];
  let extra = [];
  let loaded = false;
  let state = JSON.parse(viewer.state_json());

  // Extra marks' steps on the log's clock (they may lie beyond the log so far).
  function placeExtra() {
    const at = (step) => viewer.t_ms_of_step(step) ?? null;
    extra = extraMarks.map((m) => {
      const from = at(m.step);
      const last = Math.max(m.step + Math.max(m.span ?? 0, 0), m.step);
      let to = at(last);
      if (to === null) to = state.end_t_ms ?? from;
      return { from, to, label: String(m.label ?? "") };
    });
  }

  function refresh(cursorMoved) {
    state = JSON.parse(viewer.state_json());
    showMoment(ui, state);
    drawTimeline(ui, viewer, marks, extra, state);
    if (cursorMoved) {
      for (const callback of listeners) {
        try {
          callback(state.moment);
        } catch (error) {
          console.error("sophie viewer: an onMoment callback failed", error);
        }
      }
    }
  }

  function reloadMarks() {
    marks = JSON.parse(viewer.timeline_json());
    placeExtra();
  }

  let lastCursor = -1, lastLen = -1, lastPlaying = null, lastLive = null, lastSpeed = null, frame = 0;
  function poll() {
    frame += 1;
    const cursor = viewer.cursor(), len = viewer.events_count();
    const moved = cursor !== lastCursor || len !== lastLen;
    if (len !== lastLen) reloadMarks();
    if (moved) {
      lastCursor = cursor;
      lastLen = len;
      refresh(true);
    } else if (frame % 10 === 0) {
      // Playing stops by itself at the end; the buttons follow.
      const s = JSON.parse(viewer.state_json());
      if (s.playing !== lastPlaying || s.live !== lastLive || s.speed !== lastSpeed) refresh(false);
    }
    lastPlaying = state.playing;
    lastLive = state.live;
    lastSpeed = state.speed;
  }
  function loop() {
    poll();
    requestAnimationFrame(loop);
  }

  function load(json, first) {
    try {
      viewer.load(json);
      problem("");
    } catch (error) {
      problem(`The log does not replay past an event: ${error}`);
    }
    reloadMarks();
    if (first) {
      if (live) viewer.go_live();
      // A shared moment opens paused at its step.
      if (wantedStep !== null && !Number.isNaN(wantedStep)) {
        viewer.pause();
        viewer.seek_step(wantedStep);
      }
    }
    refresh(true);
    if (!loaded) {
      loaded = true;
      // A frame is painted by load; wait for the next one to be on screen.
      requestAnimationFrame(() => {
        window.sophieViewerReady = true;
        root.dataset.ready = "true";
      });
    }
  }

  async function fetchLog() {
    const r = await fetch(`${api}/log`, { credentials: "same-origin", cache: "no-store" });
    if (!r.ok) throw new Error(`the server answered ${r.status}`);
    return r.text();
  }

  // Controls. Nothing here talks to the server but the log's reads.
  ui.play.addEventListener("click", () => {
    if (state.playing && !state.live) viewer.pause();
    else {
      if (state.live) viewer.pause();
      viewer.play();
    }
    refresh(false);
  });
  ui.back.addEventListener("click", () => viewer.step_by(-1));
  ui.forward.addEventListener("click", () => viewer.step_by(1));
  ui.speed.addEventListener("change", () => {
    viewer.set_speed(Number(ui.speed.value));
    refresh(false);
  });
  ui.stepForm.addEventListener("submit", (e) => {
    e.preventDefault();
    if (!viewer.seek_step(Math.max(0, Math.floor(Number(ui.stepInput.value) || 0)))) problem("There is no such step (yet).");
    else problem("");
  });
  ui.trialForm.addEventListener("submit", (e) => {
    e.preventDefault();
    if (!viewer.seek_trial(Math.max(1, Math.floor(Number(ui.trialInput.value) || 1)))) problem("There is no such trial (yet).");
    else problem("");
  });
  ui.liveButton.addEventListener("click", () => {
    viewer.go_live();
    refresh(false);
  });
  ui.timeline.addEventListener("click", (e) => {
    const rect = ui.timeline.getBoundingClientRect();
    const t0 = state.first_t_ms ?? 0;
    const t1 = Math.max(state.end_t_ms ?? 0, t0 + 1);
    const f = Math.min(Math.max((e.clientX - rect.left - 4) / Math.max(rect.width - 8, 1), 0), 1);
    viewer.seek_time(t0 + f * (t1 - t0));
  });
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLElement && e.target.closest("input, textarea, select, button, [contenteditable]")) return;
    if (e.key === "ArrowLeft") viewer.step_by(-1);
    else if (e.key === "ArrowRight") viewer.step_by(1);
    else return;
    e.preventDefault();
  });
  window.addEventListener("resize", () => drawTimeline(ui, viewer, marks, extra, state));

  window.sophieViewer = Object.freeze({
    get state() {
      return JSON.parse(viewer.state_json());
    },
    get timeline() {
      return JSON.parse(viewer.timeline_json());
    },
    viewer,
    /// `callback(moment)` whenever the cursor moves (and now, once loaded).
    onMoment(callback) {
      listeners.push(callback);
      if (loaded) callback(state.moment);
    },
    /// Extra timeline marks `{step, span, label}`, drawn as coded spans.
    setMarks(extraMarksGiven) {
      extraMarks = Array.isArray(extraMarksGiven) ? extraMarksGiven.slice() : [];
      placeExtra();
      drawTimeline(ui, viewer, marks, extra, state);
    },
  });

  requestAnimationFrame(loop);

  if (live && window.EventSource) {
    let first = true;
    // EventSource reconnects by itself; the server sends the whole log again.
    const source = new EventSource(`${api}/live`);
    source.addEventListener("log", (e) => {
      load(e.data, first);
      first = false;
    });
    source.addEventListener("batch", async (e) => {
      let result;
      try {
        result = viewer.append(e.data);
      } catch (error) {
        problem(`A live batch does not replay: ${error}`);
        return;
      }
      if (result === "reload") {
        try {
          load(await fetchLog(), false);
        } catch (error) {
          problem(`The log could not be reloaded: ${error.message}`);
        }
      }
    });
    // A stream the server refused outright (not a dropped connection, which
    // EventSource retries by itself): read the log once instead.
    source.addEventListener("error", async () => {
      if (loaded || source.readyState !== EventSource.CLOSED) return;
      try {
        load(await fetchLog(), true);
      } catch (error) {
        problem(`The session's log could not be read: ${error.message}`);
      }
    });
    source.addEventListener("gone", () => {
      source.close();
      problem("This session was withdrawn: its data are deleted.");
    });
  } else {
    load(await fetchLog(), true);
  }
}

if (root) {
  try {
    await main();
  } catch (error) {
    console.error("sophie: the viewer could not start", error);
    problem(`The viewer could not start: ${error.message ?? error}`);
  }
}
