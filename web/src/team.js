// The team's colours: every vehicle of the fleet gets its own, the same on its card, its map icon,
// its track and its planned route. The first of each kind keeps the dashboard's classic colours
// (UAV red icon / navy route, ASV yellow icon / green loop); uav2, asv2 ... get the next ones.

/** Icon and track colours (bright, read on the dark offline sea), by the vehicle's number. */
const ICON = {
  uav: ["#c8102e", "#ff6fd8", "#ff8c1a", "#b388ff"],
  asv: ["#ffd400", "#00e5ff", "#76ff03", "#ffffff"],
};
/** Route colours on the map (darker, over the slick and the swaths), by the vehicle's number. */
const ROUTE = {
  uav: ["#0b1f66", "#8e24aa", "#00796b", "#5d4037"],
  asv: ["#005a1f", "#0097a7", "#c2185b", "#827717"],
};

/** A vehicle's place in its palette: its id's number ("uav2" -> 1), else a hash of the id. */
export function teamIndex(vehicleId) {
  const id = String(vehicleId || "");
  const number = id.match(/(\d+)$/);
  if (number) return Math.max(Number(number[1]) - 1, 0);
  let hash = 0;
  for (const ch of id) hash = (hash * 31 + ch.charCodeAt(0)) >>> 0;
  return hash;
}

function pick(palette, kind, vehicleId) {
  const list = palette[kind] || palette.uav;
  return list[teamIndex(vehicleId) % list.length];
}

/** The vehicle's icon / track / card colour. */
export const vehicleColour = (kind, vehicleId) => pick(ICON, kind, vehicleId);

/** The colour of the vehicle's planned route on the map. */
export const routeColour = (kind, vehicleId) => pick(ROUTE, kind, vehicleId);

/** The vehicle's kind from a plan layer's name (uav_path, spray_leg, swath -> uav; asv_* -> asv). */
export const kindOfLayer = (layer) => (String(layer).startsWith("asv") ? "asv" : "uav");
