// The operation (GET /api/operation): its state in the top bar (read on load, so a reload
// during or after an operation shows it), the mission report once it has a plan, and the
// survey mission as the UAV's mission (the survey belongs to no plan, so /api/missions has no row for it).

const STATE_TEXT = {
  idle: "idle",
  surveying: "surveying",
  mapping: "mapping the slick",
  planning: "planning",
  awaiting_approval: "awaiting approval",
  running: "running",
  completed: "completed",
  failed: "failed",
};

const STATE_CLASS = {
  completed: "pill-ok",
  failed: "pill-bad",
  awaiting_approval: "pill-warn",
};

function el(tag, attrs = {}, text = "") {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, value);
  if (text) node.textContent = text;
  return node;
}

const num = (value, digits, unit = "") => (Number.isFinite(value) ? `${value.toFixed(digits)}${unit}` : "–");
const pct = (fraction) => (Number.isFinite(fraction) ? `${(fraction * 100).toFixed(1)} %` : "–");

/** "1 min 05 s" from seconds. */
export function duration(seconds) {
  if (!Number.isFinite(seconds)) return "–";
  const s = Math.max(0, Math.round(seconds));
  const m = Math.floor(s / 60);
  return m ? `${m} min ${String(s % 60).padStart(2, "0")} s` : `${s} s`;
}

/** The top bar's line for an operation: "operation: running", "... - held: <reason>", "... - <error>". */
export function operationText(op) {
  if (!op || !op.state) return "";
  let text = `operation: ${STATE_TEXT[op.state] || op.state}`;
  if (op.plan_id) text += ` (plan #${op.plan_id})`;
  if (op.held) text += ` - held: ${op.held}`;
  else if (op.state === "failed" && op.error) text += ` - ${op.error}`;
  return text;
}

/** Show the operation's state in the pill (hidden only while idle with nothing done yet). */
export function renderOperationPill(pill, op) {
  const text = operationText(op);
  const idle = !op || (op.state === "idle" && !op.plan_id && !op.held);
  pill.hidden = idle || !text;
  if (pill.hidden) return;
  pill.textContent = text;
  pill.title = text;
  pill.dataset.state = op.state;
  pill.dataset.held = op.held ? "true" : "false";
  pill.className = `pill pill-operation ${op.held ? "pill-warn" : STATE_CLASS[op.state] || "pill-info"}`;
}

function row(list, label, value, field) {
  const div = el("div", field ? { "data-field": field } : {});
  div.append(el("dt", {}, label), el("dd", {}, value));
  list.append(div);
}

/**
 * The mission report card: times (from the operation's start), each mission's outcome, the
 * plan's coverage, ASV clearance and product. Nothing to show before the operation has a plan.
 */
export function renderReport(container, op) {
  const report = op && op.report;
  container.hidden = !report;
  if (!report) {
    container.textContent = "";
    container.dataset.key = "";
    return;
  }
  const key = JSON.stringify(report);
  if (container.dataset.key === key) return;
  container.dataset.key = key;
  container.textContent = "";
  container.dataset.final = String(Boolean(report.final));
  container.append(
    el(
      "p",
      { class: "report-title" },
      report.final
        ? `Mission report - plan #${report.plan_id} completed`
        : `Plan #${report.plan_id} under way (report so far)`,
    ),
  );
  const planned = report.planned || {};
  const list = el("dl", { class: "report-fields" });
  for (const u of planned.uav || []) {
    row(list, `${u.vehicle_id} coverage (planned)`, pct(u.coverage), `coverage-${u.vehicle_id}`);
  }
  for (const a of planned.asv || []) {
    const clear = `${num(a.clearance_min_m, 1, " m")} min${a.entered_oil ? " · ENTERS OIL" : ""}`;
    row(list, `${a.vehicle_id} clearance (planned)`, clear, `clearance-${a.vehicle_id}`);
  }
  const product = Number.isFinite(report.planned_product_kg) ? report.planned_product_kg : planned.product_kg;
  row(list, "Product (planned)", num(product, 2, " kg"), "product");
  if (Number.isFinite(planned.spill_area_m2)) row(list, "Slick area", `${(planned.spill_area_m2 / 1e4).toFixed(2)} ha`);
  const times = report.times_s || {};
  for (const [stage, label] of [
    ["planning", "Planning at"],
    ["running", "Running at"],
    ["completed", "Completed at"],
  ]) {
    if (Number.isFinite(times[stage])) row(list, label, `${duration(times[stage])}`, `time-${stage}`);
  }
  if (Number.isFinite(times.completed) && Number.isFinite(times.running)) {
    row(list, "Missions took", duration(times.completed - times.running), "time-missions");
  }
  container.append(list);
  const missions = report.missions || [];
  if (missions.length) {
    const ul = el("ul", { class: "report-missions" });
    for (const m of missions) {
      const items = Number.isFinite(m.count) ? ` · ${Math.max(m.current ?? 0, 0)}/${m.count} items` : "";
      ul.append(el("li", { "data-status": m.status || "" }, `${m.vehicle_id} mission #${m.id}: ${m.status}${items}`));
    }
    container.append(ul);
  }
  container.append(
    el(
      "p",
      { class: "muted report-note" },
      "Times count from the operation's start. Coverage, clearance and product are the plan's; the sprayed area on the map is drawn from the vehicles' tracks.",
    ),
  );
}

/**
 * The mission rows to show: the stored missions, and while the operation surveys (or maps)
 * the survey mission the UAV flies, from its own state (mission item / count).
 */
export function surveyMission(op, vehicle) {
  if (!op || !["surveying", "mapping"].includes(op.state) || !vehicle) return null;
  const count = Number(vehicle.mission_count) || 0;
  const current = Math.max(Number(vehicle.mission_current) || 0, 0);
  return {
    id: `survey-${op.uav_id}`,
    survey: true,
    plan_id: null,
    vehicle_id: op.uav_id,
    kind: "uav",
    status: op.state === "mapping" ? "holding to map" : "surveying",
    current,
    count,
    progress: count ? Math.min(current / count, 1) : 0,
    target: op.target,
  };
}
