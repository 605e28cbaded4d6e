// The operator's map: Leaflet with an offline sea background, a metric grid and a scale
// bar by default; a tile layer only when a URL is configured. One layer group per
// contract layer (docs/api.md: properties.layer).

import { byLayer, niceStep, toFeatures } from "./geojson.js";
import { kindOfLayer, routeColour, vehicleColour } from "./team.js";

const L = window.L;

/** Leixoes origin (missions and scenarios): where the map opens before any data. */
export const DEFAULT_ORIGIN = [41.179, -8.715];
const METRES_PER_DEG_LAT = 111320;

const STYLE = {
  slick: { color: "#1a1200", weight: 2, fillColor: "#2b2100", fillOpacity: 0.6 },
  predicted_slick: { color: "#8b008b", weight: 3, dashArray: "8 6", fillColor: "#c040c0", fillOpacity: 0.12 },
  uav_path: { color: "#0b1f66", weight: 2, dashArray: "4 6", opacity: 0.9 },
  spray_leg: { color: "#e65c00", weight: 2.5, opacity: 1 },
  swath: { color: "#e65c00", weight: 0, fillColor: "#ff9a3c", fillOpacity: 0.18 },
  asv_path: { color: "#005a1f", weight: 4, opacity: 1 },
  moved_route: { color: "#8b008b", weight: 2.5, dashArray: "2 6", opacity: 0.95 },
  footprint: { color: "#ffffff", weight: 2, dashArray: "6 4", fill: false },
  detection: { color: "#000000", weight: 2, dashArray: "2 4", fill: false },
  sprayed: { color: "#0a7d00", weight: 0, fillColor: "#39d353", fillOpacity: 0.45 },
};

/** The plan layers drawn in each vehicle's own route colour (team.js): one route per vehicle. */
const ROUTE_LAYERS = new Set(["uav_path", "asv_path"]);
const PANE = { sprayed: "sprayed", footprint: "footprint", detection: "footprint" };

/** Metres <-> degrees around one origin (equirectangular; exact enough for a grid). */
function localConverter(origin) {
  const [lat0, lon0] = origin;
  const perDegLon = METRES_PER_DEG_LAT * Math.cos((lat0 * Math.PI) / 180);
  return {
    toLatLng: (east, north) => [lat0 + north / METRES_PER_DEG_LAT, lon0 + east / perDegLon],
    toMetres: (lat, lon) => [(lon - lon0) * perDegLon, (lat - lat0) * METRES_PER_DEG_LAT],
  };
}

/** A metric grid of lines every 1/2/5 x 10^k metres from `origin`, labelled in metres E/N. */
class MetricGrid {
  constructor(map, origin) {
    this.map = map;
    this.origin = origin;
    this.group = L.layerGroup();
    map.createPane("grid");
    map.getPane("grid").style.zIndex = 250;
    map.getPane("grid").style.pointerEvents = "none";
    map.on("moveend zoomend resize", () => this.redraw());
  }

  setOrigin(origin) {
    this.origin = origin;
    this.redraw();
  }

  redraw() {
    const map = this.map;
    if (!map.hasLayer(this.group)) return;
    this.group.clearLayers();
    const local = localConverter(this.origin);
    const bounds = map.getBounds();
    const [west, south] = local.toMetres(bounds.getSouth(), bounds.getWest());
    const [east, north] = local.toMetres(bounds.getNorth(), bounds.getEast());
    const widthPx = Math.max(map.getSize().x, 1);
    const step = niceStep(((east - west) / widthPx) * 90);
    const line = { pane: "grid", color: "#ffffff", weight: 1, opacity: 0.55, interactive: false };
    const label = (text, latlng, cls) =>
      L.marker(latlng, {
        pane: "grid",
        interactive: false,
        keyboard: false,
        icon: L.divIcon({ className: `grid-label ${cls}`, html: text, iconSize: null }),
      });
    for (let x = Math.ceil(west / step) * step; x <= east; x += step) {
      this.group.addLayer(L.polyline([local.toLatLng(x, south), local.toLatLng(x, north)], line));
      this.group.addLayer(label(`${Math.round(x)} m E`, local.toLatLng(x, north), "grid-label-x"));
    }
    for (let y = Math.ceil(south / step) * step; y <= north; y += step) {
      this.group.addLayer(L.polyline([local.toLatLng(west, y), local.toLatLng(east, y)], line));
      this.group.addLayer(label(`${Math.round(y)} m N`, local.toLatLng(west, y), "grid-label-y"));
    }
    this.step = step;
  }
}

function vehicleIcon(kind, headingDeg, id) {
  const colour = vehicleColour(kind, id);
  const heading = Number.isFinite(headingDeg) ? headingDeg : 0;
  const shape =
    kind === "asv" ? '<path d="M16 2 L24 26 L16 21 L8 26 Z" />' : '<path d="M16 1 L27 29 L16 22 L5 29 Z" />';
  const html =
    `<svg viewBox="0 0 32 32" width="32" height="32" style="transform: rotate(${heading}deg)" aria-hidden="true">` +
    `<g fill="${colour}" stroke="#000" stroke-width="2">${shape}</g></svg>` +
    `<span class="vehicle-tag">${id}</span>`;
  return L.divIcon({ className: `vehicle-icon vehicle-${kind}`, html, iconSize: [32, 32], iconAnchor: [16, 16] });
}

export class OperatorMap {
  constructor(element, { tileUrl = "", tileAttribution = "" } = {}) {
    this.map = L.map(element, { keyboard: true, zoomControl: true, preferCanvas: false, attributionControl: true });
    this.map.attributionControl.setPrefix("Leaflet");
    this.map.setView(DEFAULT_ORIGIN, 16);
    L.control.scale({ metric: true, imperial: false, maxWidth: 200, position: "bottomleft" }).addTo(this.map);
    this.grid = new MetricGrid(this.map, DEFAULT_ORIGIN);
    // Fixed stacking whatever is redrawn when: plans < sprayed < footprint < tracks < icons.
    for (const [pane, z] of [
      ["plan", 400],
      ["sprayed", 420],
      ["footprint", 430],
      ["tracks", 440],
      ["labels", 450],
    ]) {
      this.map.createPane(pane).style.zIndex = String(z);
    }
    this.tiles = null;
    this.layers = {};
    const names = {
      slick: "Detected slick",
      predicted_slick: "Predicted slick",
      swath: "UAV swaths",
      uav_path: "UAV path",
      spray_leg: "UAV spray legs",
      asv_path: "ASV loop",
      asv_waypoint: "ASV waypoints",
      moved_route: "Routes moved with the drift",
      survey: "Survey position",
      sprayed: "Sprayed area",
      footprint: "Camera footprint",
      detection: "Live detection",
      tracks: "Vehicle tracks",
      vehicles: "Vehicles",
    };
    const overlays = { "Metric grid": this.grid.group };
    for (const [key, name] of Object.entries(names)) {
      this.layers[key] = L.layerGroup().addTo(this.map);
      overlays[name] = this.layers[key];
    }
    this.grid.group.addTo(this.map);
    this.layerControl = L.control.layers(null, overlays, { collapsed: true, position: "topright" }).addTo(this.map);
    this.vehicles = new Map(); // id -> {marker, track}
    this.sprayedSeen = new Map(); // vehicle id -> last sprayed latlng
    this.sprayRenderer = L.canvas({ padding: 0.3, pane: "sprayed" });
    this.fitted = false;
    this.routes = new Map(); // vehicle id -> {layer, colour, features}: each vehicle's planned route
    this.setTileUrl(tileUrl, tileAttribution);
    this.grid.redraw();
  }

  /** Online base map: only when a URL is configured; otherwise the offline sea and grid. */
  setTileUrl(url, attribution = "") {
    if (this.tiles) this.map.removeLayer(this.tiles);
    this.tiles = null;
    if (url) {
      this.tiles = L.tileLayer(url, { maxZoom: 20, attribution }).addTo(this.map);
      this.layerControl.addBaseLayer(this.tiles, "Tiles");
    }
    this.map.getContainer().classList.toggle("offline-sea", !url);
  }

  _draw(key, features) {
    const group = this.layers[key];
    group.clearLayers();
    if (ROUTE_LAYERS.has(key)) this._routes(key, features);
    if (!features.length) return;
    if (key === "asv_waypoint") {
      for (const feature of features) this._waypoint(group, feature);
      return;
    }
    const pane = PANE[key] || "plan";
    group.addLayer(
      L.geoJSON(
        { type: "FeatureCollection", features },
        {
          pane,
          style: (feature) => ({ ...(STYLE[key] || {}), ...this._routeStyle(key, feature), pane }),
          pointToLayer: (_f, latlng) => L.circleMarker(latlng, { radius: 4, ...(STYLE[key] || {}), pane }),
          onEachFeature: (feature, layer) => {
            const p = feature.properties || {};
            const text = [p.name, p.vehicle_id, p.index !== undefined ? `#${p.index}` : ""].filter(Boolean).join(" ");
            if (text) layer.bindTooltip(text);
          },
        },
      ),
    );
  }

  /** A route's colour: its vehicle's (several UAVs or ASVs are told apart on the map). */
  _routeStyle(key, feature) {
    if (!ROUTE_LAYERS.has(key)) return {};
    return { color: routeColour(kindOfLayer(key), (feature.properties || {}).vehicle_id) };
  }

  /** Which vehicle's route is drawn in which colour (for the browser tests and the status line). */
  _routes(key, features) {
    for (const [id, route] of [...this.routes]) if (route.layer === key) this.routes.delete(id);
    for (const feature of features) {
      const id = (feature.properties || {}).vehicle_id;
      if (!id) continue;
      const route = this.routes.get(id) || { layer: key, colour: routeColour(kindOfLayer(key), id), features: 0 };
      route.features += 1;
      this.routes.set(id, route);
    }
  }

  _waypoint(group, feature) {
    const [lon, lat] = feature.geometry.coordinates;
    const p = feature.properties || {};
    const number = p.index !== undefined ? p.index : group.getLayers().length / 2 + 1;
    group.addLayer(
      L.circleMarker([lat, lon], {
        pane: "plan",
        radius: 6,
        color: "#000",
        weight: 2,
        fillColor: "#ffffff",
        fillOpacity: 1,
      }),
    );
    const aim = Number.isFinite(p.aim_deg) ? ` aim ${Math.round(p.aim_deg)}°` : "";
    group.addLayer(
      L.marker([lat, lon], {
        pane: "labels",
        keyboard: false,
        title: `ASV waypoint ${number}${aim}`,
        icon: L.divIcon({ className: "wp-label", html: String(number), iconSize: [22, 22], iconAnchor: [-4, 24] }),
      }),
    );
  }

  /** The spill: its features go to `slick` unless they say `predicted_slick`. */
  showSpill(spill) {
    const groups = byLayer(spill, "slick");
    this._draw("slick", groups.get("slick") || []);
    if (groups.has("predicted_slick")) this._draw("predicted_slick", groups.get("predicted_slick"));
    const all = toFeatures(spill);
    if (all.length && !this.fitted) {
      const bounds = L.geoJSON({ type: "FeatureCollection", features: all }).getBounds();
      if (bounds.isValid()) {
        this.map.fitBounds(bounds.pad(0.35));
        const c = bounds.getCenter();
        this.grid.setOrigin([c.lat, c.lng]);
        this.fitted = true;
      }
    }
  }

  /** A plan's FeatureCollection: every contract layer it has. */
  showPlan(plan) {
    const groups = byLayer(plan ? plan.geojson : null, "uav_path");
    for (const key of ["swath", "uav_path", "spray_leg", "asv_path", "asv_waypoint"]) {
      this._draw(key, groups.get(key) || []);
    }
    if (groups.has("predicted_slick")) this._draw("predicted_slick", groups.get("predicted_slick"));
  }

  /**
   * The routes as uploaded when the service moved them onto the drifting slick
   * (`[{vehicle_id, waypoints: [[lat, lon], ...]}]`; the plan's own layers stay as planned).
   */
  showMovedRoutes(routes) {
    const features = routes
      .filter((r) => Array.isArray(r.waypoints) && r.waypoints.length > 1)
      .map((r) => ({
        type: "Feature",
        properties: { name: `${r.vehicle_id}: route moved with the drift`, layer: "moved_route" },
        geometry: { type: "LineString", coordinates: r.waypoints.map(([lat, lon]) => [lon, lat]) },
      }));
    this._draw("moved_route", features);
  }

  /** Where the plan's drift has taken its slick by now (the service's `GET /api/plans/{id}/predicted`). */
  showPredicted(geojson) {
    this._draw("predicted_slick", toFeatures(geojson));
  }

  /** The reported slick position the UAV surveys (`[lat, lon]`), or none. */
  showSurveyTarget(target) {
    const key = target ? target.join(",") : "";
    if (this.surveyKey === key) return;
    this.surveyKey = key;
    this.layers.survey.clearLayers();
    if (!target) return;
    const marker = L.circleMarker(target, {
      radius: 9,
      color: "#000",
      weight: 3,
      fillColor: "#ffc940",
      fillOpacity: 0.9,
      pane: "labels",
    });
    this.layers.survey.addLayer(marker.bindTooltip("reported slick: the UAV surveys here"));
  }

  /** The camera's latest fused slick (before it is stored as a spill, and as it drifts). */
  showDetection(geojson) {
    this._draw("detection", toFeatures(geojson));
  }

  showFootprint(geojson) {
    this._draw("footprint", toFeatures(geojson));
  }

  /** Sprayed area from the service (GeoJSON: replaces what was drawn for that source). */
  showSprayed(geojson) {
    this._draw("sprayed", toFeatures(geojson));
    this.sprayedFromService = true;
  }

  /** Sprayed area grown from telemetry (sprayer on) until the service sends its own. */
  growSprayed(state, widthM) {
    if (this.sprayedFromService || !state.sprayer_on) return;
    if (!Number.isFinite(state.lat_deg) || !Number.isFinite(state.lon_deg)) return;
    this._sprayAt(state.vehicle_id, L.latLng(state.lat_deg, state.lon_deg), widthM);
  }

  /** One disc of the spray width, unless the last one of this vehicle is closer than a third of it. */
  _sprayAt(vehicleId, latlng, widthM) {
    const last = this.sprayedSeen.get(vehicleId);
    if (last && last.distanceTo(latlng) < widthM / 3) return;
    this.sprayedSeen.set(vehicleId, latlng);
    this.layers.sprayed.addLayer(
      L.circle(latlng, {
        radius: widthM / 2,
        ...STYLE.sprayed,
        pane: "sprayed",
        interactive: false,
        renderer: this.sprayRenderer,
      }),
    );
  }

  /** Move (or create) a vehicle's icon and extend its track. */
  showVehicle(state) {
    const { vehicle_id: id, kind } = state;
    if (!Number.isFinite(state.lat_deg) || !Number.isFinite(state.lon_deg)) return;
    const latlng = [state.lat_deg, state.lon_deg];
    let entry = this.vehicles.get(id);
    if (!entry) {
      const marker = L.marker(latlng, { icon: vehicleIcon(kind, state.heading_deg, id), title: id, keyboard: true });
      const track = L.polyline([], {
        pane: "tracks",
        color: vehicleColour(kind, id),
        weight: 2,
        opacity: 0.95,
        interactive: false,
      });
      const outline = L.polyline([], { pane: "tracks", color: "#000", weight: 4, opacity: 0.6, interactive: false });
      this.layers.tracks.addLayer(outline);
      this.layers.tracks.addLayer(track);
      this.layers.vehicles.addLayer(marker);
      entry = { marker, track, outline, heading: state.heading_deg, kind };
      this.vehicles.set(id, entry);
    }
    entry.marker.setLatLng(latlng);
    if (entry.heading !== state.heading_deg) {
      entry.marker.setIcon(vehicleIcon(kind, state.heading_deg, id));
      entry.heading = state.heading_deg;
    }
    const points = entry.track.getLatLngs();
    const lastPoint = points[points.length - 1];
    if (!lastPoint || lastPoint.lat !== latlng[0] || lastPoint.lng !== latlng[1]) {
      entry.track.addLatLng(latlng);
      entry.outline.addLatLng(latlng);
      if (points.length > 5000) {
        entry.track.setLatLngs(points.slice(-4000));
        entry.outline.setLatLngs(points.slice(-4000));
      }
    }
    entry.marker.options.title = `${id} heading ${Math.round(state.heading_deg || 0)}°`;
  }

  /** Put a stored track (`[{time, lat, lon, alt, sprayer}]`) before the live points. */
  prependTrack(state, points, widthM) {
    const latlngs = points.filter((p) => Number.isFinite(p.lat) && Number.isFinite(p.lon)).map((p) => [p.lat, p.lon]);
    if (!latlngs.length) return;
    if (!this.vehicles.has(state.vehicle_id)) {
      const [lat, lon] = latlngs[latlngs.length - 1];
      this.showVehicle({ ...state, lat_deg: lat, lon_deg: lon });
    }
    const entry = this.vehicles.get(state.vehicle_id);
    if (!entry) return;
    const all = [...latlngs, ...entry.track.getLatLngs()];
    entry.track.setLatLngs(all);
    entry.outline.setLatLngs(all);
    if (this.sprayedFromService) return;
    for (const p of points) {
      if (p.sprayer && Number.isFinite(p.lat)) this._sprayAt(state.vehicle_id, L.latLng(p.lat, p.lon), widthM);
    }
  }

  /** For tests and the status line: what is drawn now. */
  summary() {
    const count = (key) => {
      let n = 0;
      this.layers[key].eachLayer((layer) => {
        n += layer.getLayers ? layer.getLayers().length : 1;
      });
      return n;
    };
    const out = {};
    for (const key of Object.keys(this.layers)) out[key] = count(key);
    out.grid_step_m = this.grid.step || 0;
    out.routes = Object.fromEntries([...this.routes].map(([id, r]) => [id, { ...r }]));
    out.tiles = Boolean(this.tiles);
    out.vehicle_positions = Object.fromEntries(
      [...this.vehicles].map(([id, v]) => [id, { ...v.marker.getLatLng(), track_points: v.track.getLatLngs().length }]),
    );
    return out;
  }
}
