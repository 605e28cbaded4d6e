// The operator's dashboard: wires the service's API (api.js) to the map (map.js) and the
// panels (panels.js). Every action is confirmed and shows the service's or vehicle's answer.

import { adoptTokenFromUrl, api, ApiError, getOr, getToken, LiveSocket, setToken } from "./api.js";
import { toFeatures } from "./geojson.js";
import { OperatorMap } from "./map.js";
import { operationText, renderOperationPill, renderReport, surveyMission } from "./operation.js";
import { CameraView, EventLog, renderMissions, VehiclePanel } from "./panels.js";

const TILES_KEY = "groundstation.tiles";
const $ = (selector) => document.querySelector(selector);

const state = {
  vehicles: new Map(),
  spills: [],
  plans: [],
  missions: [],
  selectedPlanId: null,
  selectedSpillId: null,
  shownSpillKey: "",
  shownPlanKey: "",
  health: null,
  operation: null,
};

// ---------------------------------------------------------------- confirmation + token

/** Ask the operator to confirm `text` in a modal dialog; resolves true on Confirm. */
function confirmAction(text) {
  const dialog = $("#confirm-dialog");
  $("#confirm-text").textContent = text;
  dialog.returnValue = "";
  dialog.showModal();
  $("#confirm-ok").focus();
  return new Promise((resolve) => {
    dialog.addEventListener("close", () => resolve(dialog.returnValue === "ok"), { once: true });
  });
}

function askToken() {
  const dialog = $("#token-dialog");
  $("#token-input").value = getToken();
  dialog.returnValue = "";
  dialog.showModal();
  return new Promise((resolve) => {
    dialog.addEventListener(
      "close",
      () => {
        if (dialog.returnValue === "ok") {
          setToken($("#token-input").value);
          socket.connect();
        }
        resolve(getToken());
      },
      { once: true },
    );
  });
}

function showAnswer(output, text, ok) {
  output.textContent = text;
  output.className = `answer ${ok ? "answer-ok" : "answer-error"}`;
}

function errorText(exc) {
  if (exc instanceof ApiError) {
    if (exc.status === 401 || exc.status === 403) return `refused: ${exc.message} (set the operator token)`;
    return exc.status ? `error ${exc.status} ${exc.code}: ${exc.message}` : exc.message;
  }
  return String(exc && exc.message ? exc.message : exc);
}

/**
 * Run one operator action: confirm, call, show the answer next to the control and in the
 * event log. Resolves with the answer or null.
 */
async function act({ question, output, call, describe, vehicleId }) {
  if (!(await confirmAction(question))) {
    showAnswer(output, "cancelled", true);
    return null;
  }
  if (!getToken()) await askToken();
  showAnswer(output, "sending…", true);
  try {
    const answer = await call();
    const text = describe(answer);
    showAnswer(output, text, true);
    log.add({ kind: "operator", vehicle_id: vehicleId, message: text, time: Date.now() });
    return answer;
  } catch (exc) {
    const text = errorText(exc);
    showAnswer(output, text, false);
    log.add({ kind: "error", vehicle_id: vehicleId, message: text, time: Date.now() }, "event-error");
    if (exc instanceof ApiError && (exc.status === 401 || exc.status === 403)) askToken();
    return null;
  }
}

// ---------------------------------------------------------------- map + panels

const params = new URLSearchParams(location.search);
if (params.has("tiles")) {
  // Given once, kept for this browser, and taken out of the address like the token.
  localStorage.setItem(TILES_KEY, params.get("tiles"));
  const url = new URL(location.href);
  url.searchParams.delete("tiles");
  history.replaceState(null, "", url.pathname + url.search + url.hash);
}
const tileUrl = localStorage.getItem(TILES_KEY) || "";
adoptTokenFromUrl();

const map = new OperatorMap($("#map"), { tileUrl });
const log = new EventLog($("#events"));
const vehicles = new VehiclePanel($("#vehicles"), onVehicleCommand);
const camera = new CameraView($("#camera-img"), $("#camera-caption"), $("#camera-live"));
const socket = new LiveSocket(onLive, onLiveStatus);
window.groundstation = { map, state }; // for the operator's console and the browser tests

$("#tiles-url").value = tileUrl;
$("#tiles-form").addEventListener("submit", (event) => {
  event.preventDefault();
  const url = $("#tiles-url").value.trim();
  if (url) localStorage.setItem(TILES_KEY, url);
  else localStorage.removeItem(TILES_KEY);
  map.setTileUrl(url);
  log.add({ kind: "operator", message: url ? `tiles from ${url}` : "offline map (no tiles)", time: Date.now() });
});
$("#token-button").addEventListener("click", askToken);
// The only submit button of each dialog is its "yes", so Enter in the token field uses the token.
$("#confirm-cancel").addEventListener("click", () => $("#confirm-dialog").close("cancel"));
$("#token-cancel").addEventListener("click", () => $("#token-dialog").close("cancel"));

/** The plan report's entry for one vehicle (report.uav / report.asv are per-vehicle lists). */
function reportFor(plan, kind, vehicleId) {
  const entries = (plan && plan.report && plan.report[kind]) || [];
  const list = Array.isArray(entries) ? entries : [entries];
  return list.find((e) => e && e.vehicle_id === vehicleId) || list[0] || {};
}

/** The plan whose mission the vehicle holds (its `mission_id`), else the selected plan. */
function planOfVehicle(vehicleId) {
  const vehicle = state.vehicles.get(vehicleId);
  const missionId = vehicle ? vehicle.mission_id : null;
  const own =
    missionId === null || missionId === undefined
      ? null
      : state.plans.find((p) => (p.missions || []).some((m) => m.id === missionId));
  return own || selectedPlan();
}

/** The width of a vehicle's sprayed strip: the UAV's planned swath (its plan's report), the ASV's spray width. */
function swathFor(kind, vehicleId) {
  const entry = reportFor(planOfVehicle(vehicleId), kind, vehicleId);
  if (kind === "uav") return Number(entry.swath_width_m) || 8.16;
  return Number(entry.spray_width_m) || 6;
}

/** A vehicle's stored track (after a reload the map still shows where it has been and sprayed). */
async function loadTrack(vehicle) {
  await poll("track", async () => {
    const points = await getOr(`/api/vehicles/${encodeURIComponent(vehicle.vehicle_id)}/track`, []);
    map.prependTrack(vehicle, points, swathFor(vehicle.kind, vehicle.vehicle_id));
  });
}

/** A UAV on the ground films no sea: say so in words the operator can read, not only in the frame. */
function showCameraNote(vehicle) {
  if (vehicle.kind !== "uav") return;
  const note = $("#camera-note");
  const onGround = !vehicle.armed && !(Number(vehicle.alt_m) > 1.0);
  note.hidden = !onGround;
  const text = `${vehicle.vehicle_id} is on the ground: its camera sees no sea, so there is no slick to detect yet.`;
  if (onGround && note.textContent !== text) note.textContent = text;
}

function onVehicle(vehicle) {
  const isNew = !state.vehicles.has(vehicle.vehicle_id);
  const merged = { ...(state.vehicles.get(vehicle.vehicle_id) || {}), ...vehicle };
  state.vehicles.set(vehicle.vehicle_id, merged);
  if (isNew) loadTrack(merged);
  vehicles.update(merged);
  map.showVehicle(merged);
  map.growSprayed(merged, swathFor(merged.kind, merged.vehicle_id));
  showCameraNote(merged);
}

function selectedPlan() {
  return state.plans.find((p) => p.id === state.selectedPlanId) || null;
}

function spillById(id) {
  return state.spills.find((s) => s.id === id) || null;
}

function syncSelect(select, items, selectedId, label) {
  const key = JSON.stringify(items.map((i) => [i.id, label(i)]));
  if (select.dataset.key !== key) {
    select.dataset.key = key;
    select.textContent = "";
    for (const item of items) {
      const option = document.createElement("option");
      option.value = String(item.id);
      option.textContent = label(item);
      select.append(option);
    }
  }
  if (selectedId !== null) select.value = String(selectedId);
}

function renderSpills() {
  const spills = [...state.spills].sort((a, b) => b.id - a.id);
  const plan = selectedPlan();
  if (state.selectedSpillId === null && (plan || spills.length))
    state.selectedSpillId = plan ? plan.spill_id : spills[0].id;
  syncSelect(
    $("#spill-select"),
    spills,
    state.selectedSpillId,
    (s) =>
      `#${s.id} ${s.name || s.source || "slick"} · ${Number.isFinite(s.area_m2) ? (s.area_m2 / 10000).toFixed(2) + " ha" : ""}`,
  );
  const spill = spillById(state.selectedSpillId) || spills[0];
  const key = spill ? `${spill.id}:${JSON.stringify(spill.geojson || null).length}` : "";
  if (key !== state.shownSpillKey) {
    state.shownSpillKey = key;
    map.showSpill(spill ? spill.geojson : null);
  }
}

function renderPlans() {
  const plans = [...state.plans].sort((a, b) => b.id - a.id);
  if (state.selectedPlanId === null && plans.length) state.selectedPlanId = plans[0].id;
  syncSelect($("#plan-select"), plans, state.selectedPlanId, (p) => `#${p.id} slick ${p.spill_id} · ${p.status}`);
  const plan = selectedPlan();
  const key = plan ? `${plan.id}:${plan.status}:${JSON.stringify(plan.geojson || null).length}` : "";
  if (key !== state.shownPlanKey) {
    state.shownPlanKey = key;
    map.showPlan(plan);
    renderDownloads(plan);
    const summary = plan ? describeReport(plan.report).replace(/^: /, "") : "";
    $("#plan-report").textContent = plan ? `Plan #${plan.id} (${plan.status}): ${summary || "no report"}` : "";
    $("#plan-report").classList.toggle("unsafe", /SAFETY|ENTERS OIL/.test(summary));
    $("#plan-capacity").textContent = plan ? capacityText(plan.report && plan.report.capacity) : "";
    $("#approve-button").disabled = !plan || plan.status !== "draft";
    renderSpills();
  }
}

async function fetchPlan(planId) {
  await poll("plan", async () => {
    upsert(state.plans, await api("GET", `/api/plans/${planId}`));
    state.shownPlanKey = "";
    renderPlans();
  });
}

/** Links to the plan's files: .plan and .waypoints per vehicle mission, GeoJSON and KML for all. */
function renderDownloads(plan) {
  const box = $("#downloads");
  box.textContent = "";
  const note = document.createElement("span");
  note.className = "muted";
  note.textContent = plan ? `Plan #${plan.id} files:` : "Downloads: plan a slick first.";
  box.append(note);
  if (!plan) return;
  const link = (format, vehicleId, text) => {
    const a = document.createElement("a");
    const query = new URLSearchParams({ format });
    if (vehicleId) query.set("vehicle_id", vehicleId);
    a.href = `/api/plans/${plan.id}/export?${query}`;
    a.setAttribute("download", "");
    a.dataset.format = format;
    a.textContent = text;
    box.append(a);
  };
  const vehicleIds = [...new Set((plan.missions || []).map((m) => m.vehicle_id))];
  for (const id of vehicleIds.length ? vehicleIds : [null]) {
    link("plan", id, `${id ? id + " " : ""}.plan`);
    link("waypoints", id, `${id ? id + " " : ""}.waypoints`);
  }
  link("geojson", null, "GeoJSON");
  link("kml", null, "KML");
}

function upsert(list, item) {
  const index = list.findIndex((x) => x.id === item.id);
  if (index >= 0) list[index] = { ...list[index], ...item };
  else list.push(item);
}

function updateSummary() {
  const s = map.summary();
  $("#map-summary").textContent =
    `grid ${s.grid_step_m} m · ${s.tiles ? "tiles" : "offline"} · ${state.vehicles.size} vehicles`;
}

// ---------------------------------------------------------------- live messages

/** A mission's progress or status from the WebSocket (`mission_id`) merged into the polled list. */
function onMissionUpdate(data) {
  const id = data.mission_id ?? data.id;
  if (id === undefined) return;
  const known = state.missions.find((m) => m.id === id);
  if (!known) return; // the next poll brings the whole record
  Object.assign(known, data, { id });
  showMissions();
}

/** The stored missions, and the survey mission while the UAV flies one (it belongs to no plan). */
function showMissions() {
  const op = state.operation;
  const survey = op ? surveyMission(op, state.vehicles.get(op.uav_id)) : null;
  renderMissions($("#missions"), state.missions, state.selectedPlanId, [survey]);
}

/** The operation's state (GET /api/operation): the top bar, the report card, the survey row. */
async function refreshOperation() {
  await poll("operation", async () => {
    const op = await getOr("/api/operation", null);
    state.operation = op;
    renderOperationPill($("#operation-status"), op);
    renderReport($("#operation-report"), op);
    const pipeline = Boolean(op && op.pipeline !== false);
    $("#operation-line").textContent = pipeline
      ? operationText(op) || "operation: idle"
      : "This service runs no operation pipeline: plan and command the vehicles below.";
    $("#survey-form").hidden = !pipeline;
    if (op && op.uav_id) $("#survey-button").textContent = `Survey with ${op.uav_id}`;
    const surveying = op && ["surveying", "mapping"].includes(op.state);
    map.showSurveyTarget(surveying && Array.isArray(op.target) ? op.target : null);
    // the last reported position as the next survey's default (the operator may type another)
    if (op && Array.isArray(op.target) && !$("#survey-lat").value && !$("#survey-lon").value) {
      $("#survey-lat").value = Number(op.target[0]).toFixed(6);
      $("#survey-lon").value = Number(op.target[1]).toFixed(6);
    }
    showMissions();
  });
}

/** The operation's own progress (pipeline: state + message; planning: stage + fraction). */
function onTaskProgress(data) {
  const pill = $("#operation-status");
  if (data.task === "plan") {
    pill.textContent = `planning: ${data.stage} ${Math.round((data.fraction || 0) * 100)} %`;
    pill.hidden = false;
  } else {
    refreshOperation(); // the state as stored (held, report) rather than the message alone
  }
}

/**
 * `spray`: either the sprayed geometry (drawn as it is) or a sprayer switching on/off at a
 * position (`{vehicle_id, on, lat_deg, lon_deg}`): that one marks the spot; the area itself
 * keeps growing from the vehicle states.
 */
function onSpray(data) {
  if (toFeatures(data.geojson || data).length) {
    map.showSprayed(data.geojson || data);
    return;
  }
  if (typeof data.on === "boolean") {
    log.add({
      kind: "spray",
      vehicle_id: data.vehicle_id,
      time: Date.now(),
      message: `sprayer ${data.on ? "ON" : "off"}`,
    });
  }
}

function onLive({ type, data }) {
  if (!data) return;
  if (type === "vehicle") onVehicle(data);
  else if (type === "progress") {
    if (data.task) onTaskProgress(data);
    else onMissionUpdate(data);
  } else if (type === "mission") onMissionUpdate(data);
  else if (type === "plan") {
    upsert(state.plans, data);
    renderPlans();
    const known = state.plans.find((p) => p.id === data.id);
    if (data.id !== undefined && !(known && known.geojson)) fetchPlan(data.id);
  } else if (type === "detection") {
    if (data.id !== undefined && data.geojson) {
      upsert(state.spills, data);
      renderSpills();
    } else {
      map.showDetection(data.geojson || data);
    }
    if (data.footprint) map.showFootprint(data.footprint);
  } else if (type === "spray") onSpray(data);
  else if (type === "event") log.add(data);
  else if (type === "alert") log.add({ kind: "alert", time: Date.now(), ...data }, "event-alert");
}

function onLiveStatus(status) {
  const pill = $("#live-status");
  const text = { open: "live: connected", closed: "live: reconnecting", "no-token": "live: no token (polling)" }[
    status
  ];
  pill.textContent = text || `live: ${status}`;
  pill.className = `pill ${status === "open" ? "pill-ok" : "pill-warn"}`;
}

// ---------------------------------------------------------------- polling (the source of truth)

/** One refresh step; an unreachable service shows in the top bar (`what` names the step). */
async function poll(what, fn) {
  try {
    await fn();
  } catch (exc) {
    if (!(exc instanceof ApiError)) throw exc;
    if (exc.status === 0) {
      const pill = $("#service-status");
      pill.textContent = "service: unreachable";
      pill.className = "pill pill-bad";
    }
  }
}

async function refreshFast() {
  await poll("vehicles", async () => {
    for (const vehicle of await api("GET", "/api/vehicles")) onVehicle(vehicle);
  });
  await poll("missions", async () => {
    state.missions = await getOr("/api/missions", []);
    showMissions();
    await refreshMovedRoutes();
  });
  await poll("events", async () => {
    for (const event of await getOr(`/api/events?since=${log.lastId}`, [])) log.add(event);
  });
  updateSummary();
}

const FLYING = new Set(["uploaded", "running", "paused"]);
const movedRoutes = new Map(); // mission id -> {key, waypoints}

/** The routes of the missions in flight that the service moved with the slick's drift (fetched once per upload). */
async function refreshMovedRoutes() {
  const moved = (state.missions || []).filter((m) => m.moved_with_drift && FLYING.has(m.status));
  for (const mission of moved) {
    // a re-upload changes the route: while "uploaded", every change of the row may be one
    const key = mission.status === "uploaded" ? `uploaded:${mission.updated}` : "flying";
    const known = movedRoutes.get(mission.id);
    if (known && (known.key === key || key === "flying")) continue;
    const detail = await getOr(`/api/missions/${mission.id}`, null);
    if (detail) movedRoutes.set(mission.id, { key, vehicle_id: mission.vehicle_id, waypoints: detail.flown_waypoints });
  }
  const live = new Set(moved.map((m) => m.id));
  for (const id of [...movedRoutes.keys()]) if (!live.has(id)) movedRoutes.delete(id);
  map.showMovedRoutes([...movedRoutes.values()]);
}

async function refreshSlow() {
  await refreshOperation();
  await poll("health", async () => {
    state.health = await api("GET", "/api/health");
    const pill = $("#service-status");
    pill.textContent = `service: ${state.health.status} ${state.health.version || ""}`.trim();
    pill.className = `pill ${state.health.status === "ok" ? "pill-ok" : "pill-warn"}`;
  });
  await poll("spills", async () => {
    state.spills = await getOr("/api/spills", []);
    renderSpills();
  });
  await poll("plans", async () => {
    const plans = await getOr("/api/plans", []);
    state.plans = Array.isArray(plans) ? plans : [plans];
    renderPlans();
  });
  // The selected plan's slick where its drift has taken it by now (nothing to draw for a still slick).
  await poll("predicted", async () => {
    const plan = selectedPlan();
    const drift = plan && plan.report ? plan.report.drift : null;
    const predicted = drift && drift.speed_mps > 0 ? await getOr(`/api/plans/${plan.id}/predicted`, null) : null;
    map.showPredicted(predicted);
  });
  // Before its first footprint the service answers an empty FeatureCollection (which clears the layer).
  await poll("footprint", async () => {
    const footprint = await getOr("/api/camera/footprint", null);
    if (footprint) map.showFootprint(footprint);
  });
}

/** Run `fn` now and `ms` after each run ends; a bug in one run is reported and the next still comes. */
function every(ms, fn) {
  const run = async () => {
    try {
      await fn();
    } catch (exc) {
      console.error("dashboard refresh failed:", exc);
    } finally {
      setTimeout(run, ms);
    }
  };
  run();
}

// ---------------------------------------------------------------- actions

$("#spill-select").addEventListener("change", (event) => {
  state.selectedSpillId = Number(event.target.value);
  renderSpills();
});

$("#plan-select").addEventListener("change", (event) => {
  state.selectedPlanId = Number(event.target.value);
  const plan = selectedPlan();
  if (plan) state.selectedSpillId = plan.spill_id; // a plan is shown over its own slick
  renderPlans();
  renderSpills();
});

$("#detect-button").addEventListener("click", async () => {
  const spill = await act({
    question: "Detect the slick from the latest fused camera detection?",
    output: $("#slick-answer"),
    call: () => api("POST", "/api/spills/detect", {}),
    describe: (s) => `detected slick #${s.id}: ${(s.area_m2 / 10000).toFixed(2)} ha`,
  });
  if (spill) {
    upsert(state.spills, spill);
    state.selectedSpillId = spill.id;
    renderSpills();
  }
});

$("#spill-upload").addEventListener("submit", async (event) => {
  event.preventDefault();
  const file = $("#spill-file").files[0];
  if (!file) {
    showAnswer($("#slick-answer"), "choose a slick file first (GeoJSON, KML, KMZ or zipped shapefile)", false);
    return;
  }
  const form = new FormData();
  form.append("file", file, file.name);
  const spill = await act({
    question: `Upload the slick file ${file.name}?`,
    output: $("#slick-answer"),
    call: () => api("POST", "/api/spills", form),
    describe: (s) => `slick #${s.id} from ${file.name}: ${(s.area_m2 / 10000).toFixed(2)} ha`,
  });
  if (spill) {
    upsert(state.spills, spill);
    state.selectedSpillId = spill.id;
    map.fitted = false; // show the new slick, wherever it is
    renderSpills();
  }
});

const planForm = $("#plan-form");
/** Swath or height + nozzle angle; in height mode the swath field shows L = sqrt(2) H tan(theta) (eq. 4.1-4.2). */
function syncSwath() {
  const f = planForm.elements;
  const bySwath = f.swath_mode.value === "swath";
  f.swath_width_m.disabled = !bySwath;
  f.spray_height_m.disabled = bySwath;
  f.nozzle_half_angle_deg.disabled = bySwath;
  if (!bySwath) {
    const swath =
      Math.SQRT2 * Number(f.spray_height_m.value) * Math.tan((Number(f.nozzle_half_angle_deg.value) * Math.PI) / 180);
    if (Number.isFinite(swath) && swath > 0) f.swath_width_m.value = swath.toFixed(2);
  }
}
planForm.addEventListener("change", syncSwath);
planForm.addEventListener("input", syncSwath);

function planRequest() {
  const f = planForm.elements;
  const body = {
    spill_id: state.selectedSpillId,
    uav_method: f.uav_method.value,
    spray_height_m: Number(f.spray_height_m.value),
    nozzle_half_angle_deg: Number(f.nozzle_half_angle_deg.value),
    border_offset_m: Number(f.border_offset_m.value),
    asv_spacing_m: Number(f.asv_spacing_m.value),
    asv_method: f.asv_method.value,
    operating_hours_per_day: Number(f.operating_hours_per_day.value),
  };
  if (f.swath_mode.value === "swath") body.swath_width_m = Number(f.swath_width_m.value);
  return body;
}

planForm.addEventListener("submit", async (event) => {
  event.preventDefault();
  if (!planForm.reportValidity()) return;
  if (state.selectedSpillId === null) {
    showAnswer($("#plan-answer"), "no slick to plan: detect one or upload a slick file first", false);
    return;
  }
  const body = planRequest();
  const swath = body.swath_width_m
    ? `swath ${body.swath_width_m} m`
    : `height ${body.spray_height_m} m, nozzle ${body.nozzle_half_angle_deg}°`;
  const plan = await act({
    question: `Plan slick #${body.spill_id}: UAV ${body.uav_method} (${swath}); ASV ${body.asv_method}, offset ${body.border_offset_m} m, spacing ${body.asv_spacing_m} m?`,
    output: $("#plan-answer"),
    call: () => api("POST", "/api/plans", body),
    describe: (p) => `plan #${p.id} ${p.status}${describeReport(p.report)}`,
  });
  if (plan) {
    upsert(state.plans, plan);
    state.selectedPlanId = plan.id;
    renderPlans();
  }
});

/** The team's capacity (the plan report's `capacity`): time to treat the slick and hectares a day. */
export function capacityText(capacity) {
  if (!capacity || !Number.isFinite(capacity.time_to_treat_h)) return "";
  const hours = capacity.operating_hours_per_day;
  const days = capacity.days >= 1 ? `${capacity.days.toFixed(1)} days at ${hours} h a day` : `within one ${hours} h day`;
  const team = (capacity.vehicles || []).length;
  return (
    `Team capacity${team ? ` (${team} vehicles)` : ""}: time to treat ${capacity.time_to_treat_h.toFixed(2)} h ` +
    `(${days}), ${capacity.hectares_per_day.toFixed(1)} ha a day for ${capacity.area_ha.toFixed(2)} ha; ` +
    `${capacity.sorties} sorties, ${capacity.product_kg.toFixed(1)} kg of product`
  );
}

function describeReport(report) {
  if (!report || typeof report !== "object") return "";
  const parts = [];
  for (const u of [].concat(report.uav || [])) {
    parts.push(
      `${u.vehicle_id} ${u.sorties ?? "?"} sortie(s), ${Math.round(u.length_m || 0)} m, ${Math.round(u.duration_s || 0)} s, swath ${Number(u.swath_width_m || 0).toFixed(1)} m`,
    );
  }
  for (const a of [].concat(report.asv || [])) {
    parts.push(
      `${a.vehicle_id} ${a.waypoints ?? "?"} waypoints, ${Math.round(a.length_m || 0)} m${a.entered_oil ? ", ENTERS OIL" : ""}`,
    );
  }
  if (Number.isFinite(report.product_kg)) parts.push(`product ${report.product_kg.toFixed(2)} kg`);
  const problems = Object.entries(report.safety || {}).flatMap(([id, v]) =>
    [].concat(v || []).map((x) => `${id}: ${x}`),
  );
  if (problems.length) parts.push(`SAFETY: ${problems.join("; ")}`);
  return parts.length ? `: ${parts.join("; ")}` : "";
}

$("#approve-button").addEventListener("click", async () => {
  const plan = selectedPlan();
  if (!plan) {
    showAnswer($("#plan-answer"), "no plan to approve", false);
    return;
  }
  const approved = await act({
    question: `Approve plan #${plan.id} for upload to the vehicles?`,
    output: $("#plan-answer"),
    call: () => api("POST", `/api/plans/${plan.id}/approve`),
    describe: (p) => `plan #${p.id} ${p.status}`,
  });
  if (approved) {
    upsert(state.plans, approved);
    renderPlans();
  }
});

$("#survey-centre").addEventListener("click", () => {
  const centre = map.map.getCenter();
  $("#survey-lat").value = centre.lat.toFixed(6);
  $("#survey-lon").value = centre.lng.toFixed(6);
});

$("#survey-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = $("#survey-form");
  if (!form.reportValidity()) return;
  const lat = Number($("#survey-lat").value);
  const lon = Number($("#survey-lon").value);
  const uav = (state.operation && state.operation.uav_id) || "the UAV";
  const op = await act({
    question: `Send ${uav} to survey the slick reported at ${lat.toFixed(5)}, ${lon.toFixed(5)}? It will take off and climb over that position until the whole slick is in view.`,
    output: $("#survey-answer"),
    vehicleId: state.operation ? state.operation.uav_id : undefined,
    call: () => api("POST", "/api/operation/survey", { lat_deg: lat, lon_deg: lon }),
    describe: (o) => `survey sent: ${operationText(o) || "operation started"}`,
  });
  if (op) await refreshOperation();
});

const COMMAND_QUESTION = {
  upload: (id, plan) => `Upload plan #${plan} to ${id}?`,
  start: (id) => `Start the mission on ${id}? It will arm and move.`,
  pause: (id) => `Pause ${id}?`,
  resume: (id) => `Resume the mission on ${id}?`,
  rtl: (id) => `Send ${id} home (return to launch)?`,
};

async function onVehicleCommand(vehicleId, command) {
  const body = { command };
  if (command === "upload") {
    const plan = selectedPlan();
    if (!plan) {
      vehicles.answer(vehicleId, "no plan selected: plan and approve one first", false);
      return;
    }
    body.plan_id = plan.id;
  }
  const card = document.querySelector(`[data-vehicle="${vehicleId}"] [data-field="answer"]`);
  const answer = await act({
    question: COMMAND_QUESTION[command](vehicleId, body.plan_id),
    output: card,
    vehicleId,
    call: () => api("POST", `/api/vehicles/${encodeURIComponent(vehicleId)}/commands`, body),
    describe: (a) => `${command}: ${a && a.result ? a.result : "ok"}`,
  });
  if (answer) refreshFast();
}

// ---------------------------------------------------------------- legend

/** Most of the map stays visible: the legend is open only where it covers at most a tenth of the
 * map (a small window gets it folded; the operator's own choice is kept). */
const LEGEND_MAX_SHARE = 0.1;
const legend = $("#legend");
let legendChosen = false;
legend.querySelector("summary").addEventListener("click", () => {
  legendChosen = true;
});
function fitLegend() {
  if (legendChosen) return;
  const box = $(".map-panel").getBoundingClientRect();
  legend.open = true;
  const open = legend.getBoundingClientRect();
  legend.open = open.width * open.height <= LEGEND_MAX_SHARE * box.width * box.height;
}
window.addEventListener("resize", fitLegend);
fitLegend();

// ---------------------------------------------------------------- start

onLiveStatus(getToken() ? "closed" : "no-token");
socket.connect();
every(1500, refreshFast);
every(4000, refreshSlow);
window.addEventListener("load", () => camera.start());
if (!getToken()) askToken();
