// The service's REST + WebSocket contract (docs/api.md), and the operator's token.
//
// The token comes from `?token=` once (then removed from the address bar) or from the
// operator; it is kept in sessionStorage, sent as `Authorization: Bearer` on every
// request and as the first message of the WebSocket (never in a URL: URLs are logged).

const TOKEN_KEY = "groundstation.token";

export class ApiError extends Error {
  constructor(status, code, message) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

/** Take `?token=` from the address once, store it, and strip it from the URL. */
export function adoptTokenFromUrl(win = window) {
  const url = new URL(win.location.href);
  const token = url.searchParams.get("token");
  if (token) {
    setToken(token);
    url.searchParams.delete("token");
    win.history.replaceState(null, "", url.pathname + url.search + url.hash);
  }
  return getToken();
}

export function getToken() {
  return sessionStorage.getItem(TOKEN_KEY) || "";
}

export function setToken(token) {
  if (token) sessionStorage.setItem(TOKEN_KEY, token.trim());
  else sessionStorage.removeItem(TOKEN_KEY);
}

/** The person-readable sentence of an error answer `{"error", "message"}` (or its text). */
async function errorOf(response) {
  let code = `http_${response.status}`;
  let message = `${response.status} ${response.statusText}`;
  const text = await response.text();
  try {
    const body = JSON.parse(text);
    code = body.error || code;
    const detail = body.message || body.detail;
    if (typeof detail === "string") message = detail;
    else if (detail) message = JSON.stringify(detail);
    if (body.result && !String(message).includes(body.result)) message += ` (vehicle answer: ${body.result})`;
  } catch {
    if (text) message = text.slice(0, 300);
  }
  return new ApiError(response.status, code, message);
}

/**
 * Call the service. `body` may be a plain object (sent as JSON) or FormData.
 * Resolves with the parsed JSON answer; rejects with ApiError (status 0 = no answer).
 */
export async function api(method, path, body = undefined) {
  const headers = { Accept: "application/json" };
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  let payload;
  if (body instanceof FormData) payload = body;
  else if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    payload = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, { method, headers, body: payload, cache: "no-store" });
  } catch (exc) {
    throw new ApiError(0, "unreachable", `the service did not answer (${exc.message})`);
  }
  if (!response.ok) throw await errorOf(response);
  const type = response.headers.get("Content-Type") || "";
  return type.includes("json") ? response.json() : response.text();
}

/** GET that answers `fallback` instead of throwing when the resource is not there yet. */
export async function getOr(path, fallback) {
  try {
    return await api("GET", path);
  } catch (exc) {
    if (exc.status === 404 || exc.status === 503) return fallback;
    throw exc;
  }
}

/**
 * A WebSocket to /api/ws that reconnects with backoff.
 * `onMessage({type, data})`, `onStatus("open" | "closed" | "no-token")`.
 */
export class LiveSocket {
  constructor(onMessage, onStatus) {
    this.onMessage = onMessage;
    this.onStatus = onStatus;
    this.ws = null;
    this.delayMs = 500;
    this.stopped = false;
    this.timer = null;
  }

  get open() {
    return this.ws !== null && this.ws.readyState === WebSocket.OPEN;
  }

  connect() {
    this.stopped = false;
    clearTimeout(this.timer);
    const token = getToken();
    if (!token) {
      this.onStatus("no-token");
      return;
    }
    if (this.ws) {
      this.ws.onclose = null;
      this.ws.close();
    }
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    // The token goes in the first message, never in the URL (URLs end up in logs).
    const ws = new WebSocket(`${scheme}//${location.host}/api/ws`);
    this.ws = ws;
    let greeted = false;
    ws.onopen = () => ws.send(JSON.stringify({ token }));
    ws.onmessage = (event) => {
      let message;
      try {
        message = JSON.parse(event.data);
      } catch {
        return;
      }
      if (!greeted) {
        // the service's "hello" comes only once the token is accepted
        greeted = true;
        this.delayMs = 500;
        this.onStatus("open");
      }
      if (message && message.type) this.onMessage(message);
    };
    ws.onclose = () => {
      this.ws = null;
      this.onStatus("closed");
      if (this.stopped) return;
      this.timer = setTimeout(() => this.connect(), this.delayMs);
      this.delayMs = Math.min(this.delayMs * 2, 10000);
    };
  }

  close() {
    this.stopped = true;
    clearTimeout(this.timer);
    if (this.ws) this.ws.close();
  }
}
