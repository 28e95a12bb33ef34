// The queue: every job with its live progress (from the event streams of the active jobs),
// node, times; a status filter; confirmed cancel and delete.
import {getJson, request, followEvents, isTerminal, ApiError} from "./api.js";
import {el, formatTime, formatDuration, statusBadge, progressBar, setNotice} from "./dom.js";

const STATUSES = ["queued", "running", "succeeded", "failed", "cancelled"];
// Browsers open at most 6 HTTP/1.1 connections per host; streams beyond this would starve the
// page's other requests. Jobs without a stream are refreshed with the list.
const MAX_STREAMS = 3;
const LIST_REFRESH_MS = 5000;

export async function queuePage(main, {signal}) {
  const filter = el("select", {id: "status-filter", "aria-label": "status filter"},
    el("option", {value: ""}, "all"), STATUSES.map((s) => el("option", {value: s}, s)));
  const count = el("span", {class: "muted", id: "job-count"});
  const tbody = el("tbody", {id: "jobs"});
  const empty = el("p", {class: "muted", id: "no-jobs", hidden: true}, "No jobs yet. ",
    el("a", {href: "#/submit"}, "Submit one."));
  main.append(
    el("div", {class: "page-head"}, el("h1", {}, "Queue"),
      el("label", {}, "Status ", filter), count),
    el("table", {class: "jobs"},
      el("thead", {}, el("tr", {}, ["Name", "Status", "Progress", "ETA", "Node", "Submitted",
        "Finished", ""].map((h) => el("th", {}, h)))),
      tbody),
    empty);

  const rows = new Map();  // id -> row
  const streams = new Map();  // id -> AbortController

  function makeRow(job) {
    const bar = progressBar();
    const row = {
      job,
      bar,
      tr: el("tr", {dataset: {id: job.id}}),
      name: el("a", {href: `#/jobs/${job.id}`, class: "job-name"}),
      status: el("td", {class: "status-cell"}),
      eta: el("td", {class: "eta"}),
      node: el("td", {class: "node"}),
      created: el("td"),
      finished: el("td"),
      cancel: el("button", {class: "cancel", type: "button"}, "Cancel"),
      remove: el("button", {class: "delete danger", type: "button"}, "Delete"),
    };
    row.cancel.addEventListener("click", () => act(row, "cancel"));
    row.remove.addEventListener("click", () => act(row, "delete"));
    row.tr.append(el("td", {}, row.name), row.status, el("td", {}, bar), row.eta, row.node,
      row.created, row.finished, el("td", {class: "actions"}, row.cancel, row.remove));
    return row;
  }

  function paint(row) {
    const j = row.job;
    row.name.textContent = j.name || j.id;
    row.status.replaceChildren(statusBadge(j.status));
    row.bar.set(j.progress ? j.progress.fraction : 0);
    row.eta.textContent = j.status === "running" ? formatDuration(j.progress && j.progress.eta_seconds) : "—";
    row.node.textContent = j.node || "—";
    row.created.textContent = formatTime(j.created_at);
    row.finished.textContent = formatTime(j.finished_at);
    row.cancel.disabled = isTerminal(j.status) || j.cancel_requested;
  }

  async function act(row, what) {
    const name = row.job.name || row.job.id;
    const question = what === "cancel" ? `Cancel the job "${name}"? Finished frames are kept.`
      : `Delete the job "${name}" and all its files?`;
    if (!window.confirm(question)) return;
    const path = `/v1/jobs/${row.job.id}${what === "cancel" ? "/cancel" : ""}`;
    try {
      const res = await request(path, {method: what === "cancel" ? "POST" : "DELETE"});
      if (!res.ok && res.status !== 404) {
        const p = await res.json().catch(() => ({}));
        throw new ApiError(res.status, p);
      }
      await load();
    } catch (e) {
      setNotice(`${what} failed: ${e.message}`, true);
    }
  }

  function follow(id) {
    const ctl = new AbortController();
    signal.addEventListener("abort", () => ctl.abort(), {once: true});
    streams.set(id, ctl);
    followEvents(id, (ev) => {
      const row = rows.get(id);
      if (!row) return;
      if (ev.type === "progress") row.job.progress = ev.data;
      if (ev.type === "status") {
        row.job.status = ev.data.status;
        if (ev.data.error) row.job.error = ev.data.error;
      }
      paint(row);
    }, ctl.signal).finally(() => {
      streams.delete(id);
      // A job that ended has new times (and frees a stream for another job). Leaving the page
      // aborts this reload: an AbortError then, which is no news to show (nor to leave uncaught).
      if (!signal.aborted && !ctl.signal.aborted)
        load().catch((e) => { if (!signal.aborted) setNotice(`reload failed: ${e.message}`, true); });
    });
  }

  function followActive() {
    const active = [...rows.values()].map((r) => r.job).filter((j) => !isTerminal(j.status));
    active.sort((a, b) => (a.status === "running" ? 0 : 1) - (b.status === "running" ? 0 : 1));
    for (const [id, ctl] of streams) {
      if (!rows.has(id)) ctl.abort();
    }
    for (const j of active) {
      if (streams.size >= MAX_STREAMS) break;
      if (!streams.has(j.id)) follow(j.id);
    }
  }

  let loading = null;
  async function load() {
    if (loading) return loading;
    loading = (async () => {
      const q = new URLSearchParams({limit: "200"});
      if (filter.value) q.set("status", filter.value);
      const {jobs} = await getJson(`/v1/jobs?${q}`, {signal});
      const seen = new Set();
      const order = [];
      for (const job of jobs) {
        seen.add(job.id);
        let row = rows.get(job.id);
        if (!row) {
          row = makeRow(job);
          rows.set(job.id, row);
        } else if (row.job.progress && job.progress &&
                   row.job.progress.fraction > job.progress.fraction) {
          // A stream's event can be newer than the list.
          job.progress = row.job.progress;
        }
        row.job = job;
        paint(row);
        order.push(row.tr);
      }
      for (const id of [...rows.keys()]) {
        if (!seen.has(id)) rows.delete(id);
      }
      tbody.replaceChildren(...order);
      count.textContent = `${jobs.length} job${jobs.length === 1 ? "" : "s"}`;
      empty.hidden = jobs.length > 0;
      followActive();
    })().finally(() => { loading = null; });
    return loading;
  }

  filter.addEventListener("change", () => load().catch((e) => setNotice(e.message, true)));
  await load();
  // New jobs from other clients appear with the list; progress comes from the streams.
  const timer = setInterval(() => load().catch(() => {}), LIST_REFRESH_MS);
  signal.addEventListener("abort", () => clearInterval(timer), {once: true});
}
