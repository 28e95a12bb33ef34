// The daemon's REST API as the page uses it. The token (when the daemon needs one) is asked for
// once, kept in sessionStorage for this tab, and sent only as an Authorization header: never in
// a URL, which would land in logs and history. Events are read with fetch and a stream parser
// because EventSource cannot send headers.

const TOKEN_KEY = "nbflip.token";
let pendingToken = null;  // the open dialog's promise: concurrent 401s share one prompt

export function token() {
  return sessionStorage.getItem(TOKEN_KEY) || "";
}

function withAuth(headers = {}) {
  const t = token();
  return t ? {...headers, Authorization: `Bearer ${t}`} : {...headers};
}

function askForToken(message) {
  if (pendingToken) return pendingToken;
  const dialog = document.getElementById("token-dialog");
  const form = document.getElementById("token-form");
  const input = document.getElementById("token-input");
  document.getElementById("token-error").textContent = message;
  input.value = "";
  pendingToken = new Promise((resolve) => {
    const done = (e) => {
      e.preventDefault();
      sessionStorage.setItem(TOKEN_KEY, input.value.trim());
      form.removeEventListener("submit", done);
      dialog.close();
      pendingToken = null;
      resolve();
    };
    form.addEventListener("submit", done);
    // Escape would leave the page without a token and without a way back to the prompt.
    dialog.addEventListener("cancel", (e) => e.preventDefault(), {once: true});
    dialog.showModal();
    input.focus();
  });
  return pendingToken;
}

export class ApiError extends Error {
  constructor(status, problem) {
    super((problem && problem.detail) || `HTTP ${status}`);
    this.status = status;
    this.problem = problem || null;
  }
}

/** fetch with the token; a 401 asks for it (again) and retries. */
export async function request(path, options = {}) {
  for (;;) {
    const res = await fetch(path, {...options, headers: withAuth(options.headers), cache: "no-store"});
    if (res.status !== 401) return res;
    await askForToken(token() ? "That token was not accepted." : "");
  }
}

async function bodyOf(res) {
  const type = res.headers.get("Content-Type") || "";
  if (res.status === 204) return null;
  if (type.includes("json")) return res.json();
  return res.text();
}

/** The JSON body of a successful answer; an ApiError (with the problem body) otherwise. */
export async function getJson(path, options = {}) {
  const res = await request(path, options);
  const body = await bodyOf(res);
  if (!res.ok) throw new ApiError(res.status, typeof body === "object" ? body : {detail: body});
  return body;
}

/** A file as a Blob (images, meshes, downloads need the token too). */
export async function getBlob(path, options = {}) {
  const res = await request(path, options);
  if (!res.ok) throw new ApiError(res.status, await bodyOf(res).catch(() => null));
  return res.blob();
}

const TERMINAL = new Set(["succeeded", "failed", "cancelled"]);
export const isTerminal = (status) => TERMINAL.has(status);

/**
 * Follows GET /v1/jobs/{id}/events until the job is terminal or `signal` aborts, calling
 * onEvent({id, type, data}) for each event (data parsed as JSON). A dropped connection
 * reconnects with Last-Event-ID, so nothing is seen twice or missed.
 */
export async function followEvents(jobId, onEvent, signal) {
  let last = 0;
  let ended = false;
  while (!ended && !signal.aborted) {
    try {
      const headers = last ? {"Last-Event-ID": String(last)} : {};
      const res = await request(`/v1/jobs/${encodeURIComponent(jobId)}/events`, {headers, signal});
      if (res.status === 404) return;  // deleted
      if (!res.ok) throw new ApiError(res.status, await bodyOf(res).catch(() => null));
      const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
      let buffer = "";
      let event = {id: null, type: "message", data: []};
      for (;;) {
        const {value, done} = await reader.read();
        if (done) break;
        buffer += value;
        const lines = buffer.split(/\r\n|\r|\n/);
        buffer = lines.pop();  // a partial line waits for the rest
        for (const line of lines) {
          if (line === "") {
            if (event.data.length) {
              if (event.id !== null) last = Number(event.id);
              let data = event.data.join("\n");
              try {
                data = JSON.parse(data);
              } catch {
                // keep the text
              }
              onEvent({id: last, type: event.type, data});
              if (event.type === "status" && isTerminal(data && data.status)) ended = true;
            }
            event = {id: null, type: "message", data: []};
          } else if (!line.startsWith(":")) {
            const colon = line.indexOf(":");
            const field = colon < 0 ? line : line.slice(0, colon);
            let v = colon < 0 ? "" : line.slice(colon + 1);
            if (v.startsWith(" ")) v = v.slice(1);
            if (field === "data") event.data.push(v);
            else if (field === "event") event.type = v;
            else if (field === "id") event.id = v;
          }
        }
      }
      // The server closes the stream at a terminal status; any other close is a drop.
      if (!ended) await sleep(1000, signal);
    } catch (e) {
      if (signal.aborted) return;
      await sleep(2000, signal);
    }
  }
}

export function sleep(ms, signal) {
  return new Promise((resolve) => {
    const t = setTimeout(resolve, ms);
    if (signal) signal.addEventListener("abort", () => { clearTimeout(t); resolve(); }, {once: true});
  });
}
