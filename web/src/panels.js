// Panels: vehicles (built once per vehicle, then updated in place so keyboard focus is
// never lost), mission progress, event log and the camera view.

import { vehicleColour } from "./team.js";

const fmt = (value, digits, unit) => (Number.isFinite(value) ? `${value.toFixed(digits)}${unit}` : "–");

function el(tag, attrs = {}, text = "") {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, value);
  if (text) node.textContent = text;
  return node;
}

/** The card's warning when the boat's GCS failsafe is off (the service's `safety.gcs_failsafe.warning`). */
export const GCS_FAILSAFE_OFF = "GCS failsafe off: a lost link will not hold the boat";

/** The signing counters of a signed link, in a line: "signed link: 120 good · refused 2 unsigned, 1 wrongly signed". */
export function signingText(signing) {
  const refused = [
    [signing.unsigned, "unsigned"],
    [signing.bad_signature, "wrongly signed"],
    [signing.replayed, "replayed"],
    [signing.stale, "stale"],
  ].filter(([n], i) => i < 2 || n > 0);
  const parts = refused.map(([n, what]) => `${Number(n) || 0} ${what}`).join(", ");
  const spoofed = signing.spoofed ? ` · ${signing.spoofed} from another address` : "";
  return `Signed link: ${Number(signing.good) || 0} good · refused ${parts}${spoofed}`;
}

export const VEHICLE_COMMANDS = [
  { command: "upload", label: "Upload", needsPlan: true },
  { command: "start", label: "Start" },
  { command: "pause", label: "Pause" },
  { command: "resume", label: "Resume" },
  { command: "rtl", label: "RTL" },
];

export class VehiclePanel {
  /** `onCommand(vehicleId, command)` is called when a command button is pressed. */
  constructor(container, onCommand) {
    this.container = container;
    this.onCommand = onCommand;
    this.cards = new Map();
  }

  _card(state) {
    const id = state.vehicle_id;
    const card = el("article", {
      class: `vehicle-card vehicle-${state.kind}`,
      "data-vehicle": id,
      "aria-label": `Vehicle ${id}`,
    });
    const title = el("h3");
    // its colour on the map (icon, track): several vehicles of a kind are told apart by it
    const colour = vehicleColour(state.kind, id);
    card.dataset.colour = colour;
    title.append(
      el("span", { class: "vehicle-swatch", style: `background: ${colour}`, "aria-hidden": "true" }),
      el("span", { class: "vehicle-id" }, id),
      el("span", { class: "vehicle-kind" }, ` ${String(state.kind).toUpperCase()}`),
    );
    const link = el("span", { class: "pill", "data-field": "link" }, "link ?");
    title.append(" ", link);
    // Safety (GET /api/vehicles' `safety`; the WebSocket's states do not carry it): hidden until known.
    const failsafe = el("p", { class: "safety-failsafe", "data-field": "failsafe", role: "status" });
    const signing = el("p", { class: "safety-signing", "data-field": "signing" });
    failsafe.hidden = signing.hidden = true;
    const grid = el("dl", { class: "vehicle-fields" });
    for (const [field, label] of [
      ["mode", "Mode"],
      ["armed", "Armed"],
      ["battery", "Battery"],
      ["speed", "Speed"],
      ["altitude", "Altitude"],
      ["mission", "Mission item"],
      ["sprayer", "Sprayer"],
      ["heading", "Heading"],
    ]) {
      const row = el("div");
      row.append(el("dt", {}, label), el("dd", { "data-field": field }, "–"));
      grid.append(row);
    }
    const buttons = el("div", { class: "row command-row", role: "group", "aria-label": `Commands for ${id}` });
    for (const spec of VEHICLE_COMMANDS) {
      const button = el(
        "button",
        { type: "button", "data-command": spec.command, "aria-label": `${spec.label} ${id}` },
        spec.label,
      );
      button.addEventListener("click", () => this.onCommand(id, spec.command));
      buttons.append(button);
    }
    const answer = el("output", { class: "answer", role: "status", "data-field": "answer" });
    card.append(title, failsafe, signing, grid, buttons, answer);
    return card;
  }

  update(state) {
    if (!state || !state.vehicle_id) return;
    let card = this.cards.get(state.vehicle_id);
    if (!card) {
      if (!this.cards.size) this.container.textContent = "";
      card = this._card(state);
      this.cards.set(state.vehicle_id, card);
      // UAVs first, then by id: the same order whatever vehicle spoke first.
      const rank = (c) => `${c.classList.contains("vehicle-uav") ? 0 : 1}${c.dataset.vehicle}`;
      const after = [...this.container.children].find((c) => rank(c) > rank(card));
      this.container.insertBefore(card, after || null);
    }
    const set = (field, text, cls) => {
      const node = card.querySelector(`[data-field="${field}"]`);
      if (node.textContent !== text) node.textContent = text;
      if (cls !== undefined) node.className = cls;
    };
    const link = state.link || (state.link_ok === false ? "lost" : "connected");
    const age = Number.isFinite(state.last_seen_s) ? ` ${state.last_seen_s.toFixed(1)} s` : "";
    set("link", `link ${link}${age}`, `pill pill-${link === "connected" ? "ok" : link === "lost" ? "bad" : "warn"}`);
    set("mode", state.mode || "UNKNOWN");
    set("armed", state.armed ? "ARMED" : "disarmed", state.armed ? "armed" : "");
    const battery = state.battery_pct;
    set("battery", fmt(battery, 0, " %"), Number.isFinite(battery) && battery < 25 ? "bad" : "");
    set("speed", fmt(state.ground_speed_mps, 1, " m/s"));
    set("altitude", fmt(state.alt_m, 1, " m"));
    set("heading", fmt(state.heading_deg, 0, "°"));
    const count = state.mission_count || 0;
    set("mission", count ? `${Math.max(state.mission_current, 0)} / ${count}` : "none");
    set("sprayer", state.sprayer_on ? "ON" : "off", state.sprayer_on ? "spraying" : "");
    card.dataset.mode = state.mode || "";
    card.dataset.armed = String(Boolean(state.armed));
    if (state.safety !== undefined) this._safety(card, state.safety);
  }

  /** The GCS failsafe (a warning when it is off) and, on a signed link, the signing counters. */
  _safety(card, safety) {
    const failsafe = safety ? safety.gcs_failsafe : null;
    const warn = card.querySelector('[data-field="failsafe"]');
    warn.hidden = !failsafe;
    card.dataset.failsafe = failsafe ? (failsafe.off ? "off" : "on") : "unknown";
    if (failsafe) {
      const text = failsafe.off ? failsafe.warning || GCS_FAILSAFE_OFF : failsafe.text || "GCS failsafe on";
      if (warn.textContent !== text) warn.textContent = text;
      warn.className = `safety-failsafe ${failsafe.off ? "safety-warning" : "muted"}`;
      warn.title = failsafe.off ? failsafe.text || "" : "";
    }
    const signing = safety ? safety.signing : null;
    const line = card.querySelector('[data-field="signing"]');
    line.hidden = !(signing && signing.on);
    if (signing && signing.on) {
      const text = signingText(signing);
      if (line.textContent !== text) line.textContent = text;
      line.className = `safety-signing ${signing.refused > 0 ? "safety-refused" : "muted"}`;
    }
  }

  answer(vehicleId, text, ok) {
    const card = this.cards.get(vehicleId);
    if (!card) return;
    const node = card.querySelector('[data-field="answer"]');
    node.textContent = text;
    node.className = `answer ${ok ? "answer-ok" : "answer-error"}`;
  }
}

/**
 * Progress bars: every mission (sortie) of the plan being shown, UAVs first; without a
 * plan, the latest mission of each vehicle.
 */
export function renderMissions(container, missions, planId = null, extra = []) {
  let rows = planId === null ? [] : missions.filter((m) => m.plan_id === planId);
  if (!rows.length) {
    const latest = new Map();
    for (const m of missions) {
      const prev = latest.get(m.vehicle_id);
      if (!prev || m.id > prev.id) latest.set(m.vehicle_id, m);
    }
    rows = [...latest.values()];
  }
  // A mission outside any plan (the survey) replaces what its vehicle flew before.
  for (const m of extra.filter(Boolean)) rows = [m, ...rows.filter((r) => r.vehicle_id !== m.vehicle_id)];
  if (!rows.length) {
    container.innerHTML = '<p class="muted">No mission uploaded.</p>';
    return;
  }
  const kindRank = (m) => (m.kind === "uav" ? 0 : m.kind === "asv" ? 1 : 2);
  rows.sort((a, b) => kindRank(a) - kindRank(b) || String(a.vehicle_id).localeCompare(b.vehicle_id) || a.id - b.id);
  const perVehicle = new Map();
  container.textContent = "";
  for (const m of rows) {
    const n = (perVehicle.get(m.vehicle_id) || 0) + 1;
    perVehicle.set(m.vehicle_id, n);
    const pct = Math.round(Math.min(Math.max(Number(m.progress) || 0, 0), 1) * 100);
    const row = el("div", {
      class: `mission${m.survey ? " mission-survey" : ""}`,
      "data-vehicle": m.vehicle_id,
      "data-status": m.status || "",
    });
    const label = el("div", { class: "mission-label" });
    const items = Number.isFinite(m.count) && m.count ? ` · item ${Math.max(m.current ?? 0, 0)}/${m.count}` : "";
    const sortie = m.survey ? " survey" : m.kind === "uav" ? ` sortie ${n}` : "";
    label.append(
      el("strong", {}, m.vehicle_id),
      `${sortie} · ${m.status}${items}`,
      el("span", { class: "mission-pct" }, `${pct} %`),
    );
    const bar = el("div", {
      class: `bar bar-${m.status}`,
      role: "progressbar",
      "aria-valuemin": "0",
      "aria-valuemax": "100",
      "aria-valuenow": String(pct),
      "aria-label": `${m.vehicle_id}${sortie} mission progress`,
    });
    const fill = el("div", { class: "bar-fill" });
    fill.style.width = `${pct}%`;
    bar.append(fill);
    row.append(label, bar);
    container.append(row);
  }
}

function clock(time) {
  let date;
  if (typeof time === "number") date = new Date(time < 1e12 ? time * 1000 : time);
  else date = new Date(time);
  return Number.isNaN(date.getTime()) ? String(time ?? "") : date.toLocaleTimeString([], { hour12: false });
}

export class EventLog {
  constructor(list, limit = 300) {
    this.list = list;
    this.limit = limit;
    this.seen = new Set();
    this.lastId = 0;
  }

  /** Add one event `{id?, time, kind, vehicle_id?, message, who?}`; local ones have no id. */
  add(event, level = "") {
    if (event.id !== undefined && event.id !== null) {
      if (this.seen.has(event.id)) return;
      this.seen.add(event.id);
      this.lastId = Math.max(this.lastId, Number(event.id) || 0);
    }
    const kind = event.kind || "event";
    const item = el("li", { class: `event event-${kind} ${level}`.trim() });
    item.append(
      el("time", {}, clock(event.time ?? Date.now())),
      el("span", { class: "event-kind" }, kind),
      event.vehicle_id ? el("span", { class: "event-vehicle" }, event.vehicle_id) : "",
      el("span", { class: "event-message" }, event.message || ""),
      event.who ? el("span", { class: "event-who" }, `by ${event.who}`) : "",
    );
    this.list.prepend(item);
    while (this.list.children.length > this.limit) this.list.lastElementChild.remove();
  }
}

/**
 * The camera view: the MJPEG stream (the default: the service holds the request until the
 * first frame of a configured camera) or a snapshot of latest.jpg every `periodMs`. Without a
 * camera (health says none is configured and no frame came) the stream is not opened (the
 * service would answer 503): the view says so and asks health again every `periodMs` x 5.
 * `hasFrame` turns true once a frame has been shown.
 */
export class CameraView {
  constructor(img, caption, liveBox, periodMs = 1000) {
    this.img = img;
    this.caption = caption;
    this.liveBox = liveBox;
    this.periodMs = periodMs;
    this.url = null;
    this.timer = null;
    this.hasFrame = false;
    liveBox.addEventListener("change", () => this.start());
  }

  async start() {
    clearTimeout(this.timer);
    if (this.liveBox.checked) {
      if (!(await this._hasCamera())) {
        this._none("No camera is configured in the service.");
        this.timer = setTimeout(() => this.start(), this.periodMs * 5);
        return;
      }
      if (this.url) URL.revokeObjectURL(this.url);
      this.url = null;
      this.img.onerror = () => this._none("The live stream is not available.");
      this.img.onload = () => this._shown("live MJPEG stream with the detection overlay");
      this.img.src = "/api/camera/stream.mjpg";
      this.caption.textContent = "Waiting for the first camera frame…";
      return;
    }
    this.img.onload = null;
    this.img.onerror = null;
    this._snapshot();
  }

  async _hasCamera() {
    try {
      const response = await fetch("/api/health", { cache: "no-store" });
      const camera = response.ok ? (await response.json()).camera : null;
      return !camera || camera.configured || camera.frames > 0;
    } catch {
      return true; // the stream's own error says what is wrong
    }
  }

  _none(text) {
    this.img.hidden = true;
    this.caption.textContent = text;
  }

  _shown(text) {
    this.hasFrame = true;
    this.img.hidden = false;
    this.caption.textContent = text;
  }

  async _snapshot() {
    try {
      const response = await fetch("/api/camera/latest.jpg", { cache: "no-store" });
      if (response.ok && (response.headers.get("Content-Type") || "").startsWith("image/")) {
        const blob = await response.blob();
        const url = URL.createObjectURL(blob);
        this.img.src = url;
        if (this.url) URL.revokeObjectURL(this.url);
        this.url = url;
        this._shown(`latest frame with detection overlay · ${new Date().toLocaleTimeString([], { hour12: false })}`);
      } else {
        this._none("No camera frame yet.");
      }
    } catch {
      this._none("The camera is not reachable.");
    }
    if (!this.liveBox.checked) this.timer = setTimeout(() => this._snapshot(), this.periodMs);
  }
}
