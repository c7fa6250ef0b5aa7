// The JSON API, with the token the user signed in with (kept in localStorage).
const TOKEN_KEY = "simknot.token";
const WHO_KEY = "simknot.who";

export class ApiError extends Error {
  constructor(status, problem) {
    super(problem?.detail || problem?.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem;
  }
}

export function token() {
  return localStorage.getItem(TOKEN_KEY);
}

export function who() {
  return localStorage.getItem(WHO_KEY);
}

export function signIn(secret, name) {
  localStorage.setItem(TOKEN_KEY, secret);
  localStorage.setItem(WHO_KEY, name);
}

export function signOut() {
  localStorage.removeItem(TOKEN_KEY);
  localStorage.removeItem(WHO_KEY);
}

/** Fetch `/api/v1${path}` as JSON; a problem+json answer throws an ApiError. */
export async function api(path, { method = "GET", body, secret } = {}) {
  const headers = { Accept: "application/json" };
  const bearer = secret ?? token();
  if (bearer) headers.Authorization = `Bearer ${bearer}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const response = await fetch(`/api/v1${path}`, {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (response.status === 204) return null;
  const data = await response.json().catch(() => null);
  if (!response.ok) {
    if (response.status === 401 && secret === undefined) {
      signOut();
      window.dispatchEvent(new CustomEvent("simknot:signed-out"));
    }
    throw new ApiError(response.status, data);
  }
  return data;
}

/** A query string from an object, leaving out null/undefined/"" values; arrays repeat. */
export function query(params) {
  const search = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    if (value === null || value === undefined || value === "") continue;
    for (const v of Array.isArray(value) ? value : [value]) search.append(key, String(v));
  }
  const text = search.toString();
  return text ? `?${text}` : "";
}

/** Every item of a paginated list (follows next_cursor; at most `pages` pages). */
export async function all(path, params = {}, pages = 20) {
  const items = [];
  let cursor = null;
  for (let i = 0; i < pages; i++) {
    const page = await api(path + query({ ...params, limit: 500, cursor }));
    items.push(...page.items);
    cursor = page.next_cursor;
    if (!cursor) break;
  }
  return items;
}
