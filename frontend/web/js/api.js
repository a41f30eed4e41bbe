// The REST API under /api/v1: bearer token from the browser session, errors as ApiError with the API's detail.

const BASE = '/api/v1';
const TOKEN_KEY = 'simuser.token';

/** An answer other than 2xx; `message` is the API's `detail` in plain words. */
export class ApiError extends Error {
  constructor(status, detail) {
    super(detailText(detail) || `the server answered ${status}`);
    this.status = status;
    this.detail = detail;
  }
}

/** FastAPI's `detail`: a string, or (for a malformed request) a list of {loc, msg}; as readable lines, one a problem. */
export function detailLines(detail) {
  if (typeof detail === 'string') return [detail];
  if (Array.isArray(detail)) {
    return detail.map((item) => {
      const where = (item.loc ?? []).filter((part) => part !== 'body').join('.');
      return where ? `${where}: ${item.msg}` : item.msg;
    });
  }
  return detail == null ? [] : [JSON.stringify(detail)];
}

function detailText(detail) {
  return detailLines(detail).join('; ');
}

export function getToken() {
  return sessionStorage.getItem(TOKEN_KEY);
}

export function setToken(token) {
  sessionStorage.setItem(TOKEN_KEY, token);
}

export function clearToken() {
  sessionStorage.removeItem(TOKEN_KEY);
}

/** Called with the ApiError of every 401, so that the app can send the user back to sign-in. */
let onUnauthorized = () => {};

export function setUnauthorizedHandler(handler) {
  onUnauthorized = handler;
}

function authHeaders(token = getToken()) {
  return token ? { Authorization: `Bearer ${token}` } : {};
}

async function errorOf(response) {
  let detail = null;
  try {
    detail = (await response.json()).detail;
  } catch {
    detail = response.statusText;
  }
  const error = new ApiError(response.status, detail);
  if (response.status === 401) onUnauthorized(error);
  return error;
}

async function send(method, path, { json, token } = {}) {
  const headers = authHeaders(token);
  const init = { method, headers };
  if (json !== undefined) {
    headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(json);
  }
  let response;
  try {
    response = await fetch(`${BASE}${path}`, init);
  } catch (error) {
    throw new ApiError(0, `the server cannot be reached (${error.message})`);
  }
  if (!response.ok) throw await errorOf(response);
  return response;
}

async function json(method, path, options) {
  const response = await send(method, path, options);
  return response.status === 204 ? null : response.json();
}

async function blob(path) {
  return (await send('GET', path)).blob();
}

/** Save `data` (a Blob) as a file: an object URL clicked as a download link, then revoked. */
function saveBlob(data, filename) {
  const url = URL.createObjectURL(data);
  const link = document.createElement('a');
  link.href = url;
  link.download = filename;
  link.hidden = true;
  document.body.append(link);
  link.click();
  link.remove();
  // Some browsers read the URL after click() returns.
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

/**
 * Upload a device with XMLHttpRequest, which reports upload progress (fetch does not):
 * `onProgress(fraction)` as bytes go out; resolves with the stored device, rejects with ApiError.
 */
export function uploadDevice(file, { name = null, onProgress = () => {} } = {}) {
  return new Promise((resolve, reject) => {
    const request = new XMLHttpRequest();
    request.open('POST', `${BASE}/devices`);
    for (const [header, value] of Object.entries(authHeaders())) request.setRequestHeader(header, value);
    request.responseType = 'json';
    request.upload.addEventListener('progress', (event) => {
      if (event.lengthComputable) onProgress(event.loaded / event.total);
    });
    request.addEventListener('load', () => {
      if (request.status >= 200 && request.status < 300) {
        onProgress(1);
        resolve(request.response);
        return;
      }
      const error = new ApiError(request.status, request.response?.detail ?? request.statusText);
      if (request.status === 401) onUnauthorized(error);
      reject(error);
    });
    request.addEventListener('error', () => reject(new ApiError(0, 'the upload did not reach the server')));
    request.addEventListener('abort', () => reject(new ApiError(0, 'the upload was cancelled')));
    const form = new FormData();
    form.append('file', file, file.name);
    if (name) form.append('name', name);
    request.send(form);
  });
}

/** `load()`'s answer, asked once and kept while the page lives (asked again after a failure). */
function once(load) {
  let answer = null;
  return () => {
    answer ??= load().catch((error) => {
      answer = null;
      throw error;
    });
    return answer;
  };
}

/** The API's OpenAPI document (public, outside /api/v1): the request bodies' own bounds and defaults. */
async function openapi() {
  let response;
  try {
    response = await fetch('/openapi.json');
  } catch (error) {
    throw new ApiError(0, `the server cannot be reached (${error.message})`);
  }
  if (!response.ok) throw await errorOf(response);
  return response.json();
}

/** Fetch a file that needs the bearer header (a link cannot send it) and save it as `filename`. */
async function download(path, filename) {
  const data = await blob(path);
  saveBlob(data, filename);
  return data;
}

/** `path` with the query's set values (empty strings and null left out) as its search part. */
function withQuery(path, query) {
  const search = new URLSearchParams(Object.entries(query).filter(([, value]) => value !== '' && value != null)).toString();
  return search ? `${path}?${search}` : path;
}

export const api = {
  me: (token) => json('GET', '/me', { token }),
  trainedUsers: () => json('GET', '/trained-users'),
  /** The tasks and their parameters as JSON Schema; the server's answer does not change while it runs. */
  tasks: once(() => json('GET', '/tasks')),
  openapi: once(openapi),

  devices: () => json('GET', '/devices'),
  device: (id) => json('GET', `/devices/${id}`),
  deleteDevice: (id) => json('DELETE', `/devices/${id}`),
  devicePreview: (id) => blob(`/devices/${id}/preview.png`),

  jobs: (query = {}) => json('GET', withQuery('/jobs', query)),
  job: (id) => json('GET', `/jobs/${id}`),
  submitJob: (body) => json('POST', '/jobs', { json: body }),
  cancelJob: (id) => json('POST', `/jobs/${id}/cancel`),
  summary: (id) => json('GET', `/jobs/${id}/summary`),
  trialsCsv: async (id) => (await send('GET', `/jobs/${id}/trials.csv`)).text(),
  plot: (id, name) => blob(`/jobs/${id}/plots/${name}.svg`),
  replay: (id) => json('POST', `/jobs/${id}/replay`),
  download: (id, file, filename) => download(`/jobs/${id}/${file}`, filename),

  studies: () => json('GET', '/studies'),
  study: (id) => json('GET', `/studies/${id}`),
  submitStudy: (body) => json('POST', '/studies', { json: body }),
  cancelStudy: (id) => json('POST', `/studies/${id}/cancel`),
  /** Episodes per condition to detect a difference, from a pilot evaluation: {pilot, difference_ms, power?}. */
  power: (query) => json('GET', withQuery('/studies/power', query)),
  studyAnalysis: (id) => json('GET', `/studies/${id}/results/analysis`),
  /** A study's plot as SVG text, to be inlined. */
  studyPlot: async (id, name) => (await send('GET', `/studies/${id}/results/plots/${name}`)).text(),
  studyDownload: (id, file, filename) => download(`/studies/${id}/results/${file}`, filename),
};
