// The HTTP and WebSocket client of the dashboard. The page is served without a token; the
// token, if any, comes from the page's own `?token=` and goes on every call from here.

const params = new URLSearchParams(window.location.search);
const token = params.get('token') || '';

/** An error from the API, carrying its envelope's stable `code`. */
export class ApiError extends Error {
  constructor(status, code, message) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

// Relative to the page, so the dashboard also works behind a path-prefixing proxy.
function url(path) {
  return new URL(path.replace(/^\//, ''), document.baseURI).toString();
}

/** `fetch` with the bearer token and the error envelope decoded; resolves to JSON or null. */
export async function request(method, path, body) {
  const headers = {};
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  let response;
  try {
    response = await fetch(url(path), {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (e) {
    throw new ApiError(0, 'network', `${method} ${path}: ${e.message}`);
  }
  const text = await response.text();
  let json = null;
  if (text) {
    try {
      json = JSON.parse(text);
    } catch {
      json = null;
    }
  }
  if (!response.ok) {
    const err = json && json.error;
    if (err && typeof err.code === 'string') {
      throw new ApiError(response.status, err.code, err.message);
    }
    throw new ApiError(response.status, 'http_' + response.status, `${method} ${path}: ${text.slice(0, 200)}`);
  }
  return json;
}

/** `GET` of a non-JSON body (an SVG figure) with the token; the error envelope decoded. */
export async function requestText(path) {
  const headers = {};
  if (token) headers.Authorization = `Bearer ${token}`;
  let response;
  try {
    response = await fetch(url(path), { headers });
  } catch (e) {
    throw new ApiError(0, 'network', `GET ${path}: ${e.message}`);
  }
  const text = await response.text();
  if (!response.ok) {
    let err = null;
    try {
      err = JSON.parse(text).error;
    } catch {
      err = null;
    }
    if (err && typeof err.code === 'string') throw new ApiError(response.status, err.code, err.message);
    throw new ApiError(response.status, 'http_' + response.status, `GET ${path}: ${text.slice(0, 200)}`);
  }
  return text;
}

/** The stream's URL for a session, with `?token=`: browsers cannot set headers on a socket. */
export function streamUrl(id, rateHz) {
  const u = new URL(url(`v1/sessions/${encodeURIComponent(id)}/stream`));
  u.protocol = u.protocol === 'https:' ? 'wss:' : 'ws:';
  u.searchParams.set('rate_hz', String(rateHz));
  if (token) u.searchParams.set('token', token);
  return u.toString();
}
