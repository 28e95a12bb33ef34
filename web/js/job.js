// One job: status and progress, the latest preview (live) with a frame scrubber and play, the
// 3D surface of the chosen frame, the stats plots, downloads, the scene and the event log. All
// of it follows the job's event stream: a finished frame adds itself everywhere.
import {getJson, getBlob, request, followEvents, isTerminal, token, ApiError} from "./api.js";
import {el, formatTime, formatDuration, statusBadge, progressBar, setNotice} from "./dom.js";
import {LinePlot} from "./plot.js";
import {SurfaceView} from "./view3d.js";

const MAX_LOG_ROWS = 400;
const MAX_PREVIEWS = 120;  // decoded previews kept for scrubbing; older ones are fetched again

export async function jobPage(main, {signal, params}) {
  const id = params[0];
  const base = `/v1/jobs/${id}`;
  let job = await getJson(base, {signal});
  const scene = await getJson(`${base}/scene`, {signal}).catch(() => null);

  // --- head: name, status, progress, times, actions
  const bar = progressBar();
  const status = el("span", {id: "job-status"});
  const eta = el("span", {class: "eta", id: "job-eta"});
  const times = el("dl", {class: "times"});
  const error = el("p", {class: "error", id: "job-error"});
  const cancel = el("button", {type: "button", id: "cancel-job"}, "Cancel");
  const remove = el("button", {type: "button", id: "delete-job", class: "danger"}, "Delete");
  const title = el("h1", {id: "job-name"});
  main.append(
    el("div", {class: "page-head"}, title, status, el("span", {class: "actions"}, cancel, remove)),
    el("div", {class: "job-progress"}, bar, eta), times, error);

  function paintHead() {
    title.textContent = job.name || job.id;
    document.title = `${job.name || job.id} · nbflip`;
    status.replaceChildren(statusBadge(job.status));
    bar.set(job.progress ? job.progress.fraction : 0);
    const p = job.progress || {};
    const frameText = p.frame === null || p.frame === undefined ? "" : `frame ${p.frame} of ${p.frames}`;
    eta.textContent = [frameText, job.status === "running" ? `ETA ${formatDuration(p.eta_seconds)}` : ""]
      .filter(Boolean).join(" · ");
    const pairs = [["id", job.id], ["node", job.node || "—"], ["submitted", formatTime(job.created_at)],
      ["started", formatTime(job.started_at)], ["finished", formatTime(job.finished_at)]];
    times.replaceChildren(...pairs.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
    error.textContent = job.error || "";
    cancel.disabled = isTerminal(job.status) || job.cancel_requested;
  }
  paintHead();

  cancel.addEventListener("click", async () => {
    if (!window.confirm(`Cancel the job "${job.name}"? Finished frames are kept.`)) return;
    const res = await request(`${base}/cancel`, {method: "POST"});
    if (res.ok) job = await res.json();
    else setNotice(`cancel failed: ${(await res.json().catch(() => ({}))).detail || res.status}`, true);
    paintHead();
  });
  remove.addEventListener("click", async () => {
    if (!window.confirm(`Delete the job "${job.name}" and all its files?`)) return;
    const res = await request(base, {method: "DELETE"});
    if (res.ok || res.status === 404) window.location.hash = "#/";
    else setNotice(`delete failed: ${res.status}`, true);
  });

  // --- preview with scrubber and play; 3D view beside it
  const preview = el("img", {id: "preview", alt: "preview of the chosen frame"});
  const scrub = el("input", {type: "range", id: "scrubber", min: "0", max: "0", value: "0",
    "aria-label": "frame"});
  const play = el("button", {type: "button", id: "play"}, "Play");
  const frameLabel = el("span", {id: "frame-label", class: "muted"}, "no frames yet");
  const view = new SurfaceView(id);
  main.append(el("section", {class: "media"},
    el("figure", {class: "preview-box"}, preview,
      el("div", {class: "scrub"}, play, scrub, frameLabel)),
    view.root));

  // --- plots
  const plots = [
    new LinePlot("particles", [{label: "particles", key: "particles"}]),
    new LinePlot("liquid volume (m³)", [{label: "liquid", key: "liquid_volume"},
      {label: "target", key: "target_volume"}]),
    new LinePlot("kinetic energy (J)", [{label: "kinetic energy", key: "kinetic_energy"}]),
    new LinePlot("seconds per frame", [{label: "wall seconds", key: "wall_seconds"}]),
    new LinePlot("PCG iterations (max per frame)", [{label: "iterations", key: "pcg_iterations"}]),
  ];
  main.append(el("h2", {}, "Stats"), el("section", {class: "plots", id: "plots"}, plots.map((p) => p.root)));

  // --- downloads, scene, events
  const downloads = el("tbody", {id: "downloads"});
  const sceneText = el("pre", {class: "scene", id: "scene-text"},
    scene ? JSON.stringify(scene, null, 2) : "(the scene is not available)");
  const log = el("tbody", {id: "event-log"});
  main.append(
    el("h2", {}, "Downloads"),
    el("p", {}, el("a", {href: `${base}/stats`, class: "download", download: "stats.json"}, "stats (JSON)"), " · ",
      el("a", {href: `${base}/scene`, class: "download", download: "scene.json"}, "scene (JSON)")),
    el("table", {class: "downloads"}, el("thead", {}, el("tr", {}, el("th", {}, "frame"),
      el("th", {}, "time (s)"), el("th", {}, "files"))), downloads),
    el("div", {class: "two"},
      el("section", {}, el("h2", {}, "Scene (as the daemon runs it, defaults filled in)"), sceneText),
      el("section", {}, el("h2", {}, "Events"),
        el("div", {class: "log-box"}, el("table", {class: "log"}, el("thead", {}, el("tr", {},
          el("th", {}, "#"), el("th", {}, "event"), el("th", {}, "data"))), log)))));

  // Downloads carry the token when there is one: fetched, then saved from a blob URL.
  main.addEventListener("click", async (e) => {
    const a = e.target.closest("a.download");
    if (!a || !token()) return;
    e.preventDefault();
    let blob;
    try {
      blob = await getBlob(a.getAttribute("href"));
    } catch (err) {
      setNotice(`download failed: ${err.message}`, true);
      return;
    }
    const url = URL.createObjectURL(blob);
    const save = el("a", {href: url, download: a.getAttribute("download") || ""});
    document.body.append(save);
    save.click();
    save.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10000);
  }, {signal});

  // --- frames: from /frames, then from frame events
  const frames = new Map();  // frame number -> {frame, time, files}
  const previewUrls = new Map();  // frame number -> blob URL
  let following = true;  // the scrubber sits on the newest frame and moves with it
  let index = 0;

  const withPreview = () => [...frames.values()].filter((f) => f.files["preview.png"])
    .sort((a, b) => a.frame - b.frame);

  async function previewUrl(f) {
    if (!previewUrls.has(f.frame)) {
      previewUrls.set(f.frame, getBlob(f.files["preview.png"]).then((b) => URL.createObjectURL(b)));
      for (const [frame, url] of previewUrls) {
        if (previewUrls.size <= MAX_PREVIEWS) break;
        if (frame === f.frame) continue;
        previewUrls.delete(frame);
        url.then((u) => URL.revokeObjectURL(u)).catch(() => {});
      }
    }
    return previewUrls.get(f.frame);
  }

  // Calls of showIndex overlap (each waits for its preview); only the newest may set the image,
  // or a slower fetch of an older frame lands last and the newest frame never shows.
  let latestShow = 0;
  async function showIndex(i) {
    const call = ++latestShow;
    const list = withPreview();
    const all = [...frames.values()].sort((a, b) => a.frame - b.frame);
    if (!all.length) return;
    index = Math.max(0, Math.min(i, Math.max(list.length, 1) - 1));
    const f = list[index] || all[all.length - 1];
    frameLabel.textContent = `frame ${f.frame} · t = ${Number(f.time).toFixed(3)} s`;
    if (f.files["preview.png"]) {
      const url = await previewUrl(f).catch(() => null);
      // Left while the preview loaded: its blob URL is revoked by now, and an image pointed at a
      // revoked URL logs a failed load (net::ERR_FILE_NOT_FOUND).
      if (url && !signal.aborted && call === latestShow) {
        preview.src = url;
        preview.dataset.frame = String(f.frame);
      }
    }
    view.show(f);
  }

  function addFrame(f) {
    if (!f || typeof f.frame !== "number") return;
    const files = {};
    for (const [name, url] of Object.entries(f.files || {})) files[name] = url;
    frames.set(f.frame, {frame: f.frame, time: f.time, files});
  }

  function frameFromEvent(data) {
    const files = {};
    for (const name of data.files || []) files[name] = `${base}/frames/${data.frame}/${name}`;
    return {frame: data.frame, time: data.time, files};
  }

  function paintFrames() {
    const list = withPreview();
    scrub.max = String(Math.max(0, list.length - 1));
    if (following) scrub.value = scrub.max;
    const sorted = [...frames.values()].sort((a, b) => a.frame - b.frame);
    downloads.replaceChildren(...sorted.map((f) => el("tr", {}, el("td", {}, String(f.frame)),
      el("td", {}, Number(f.time).toFixed(3)),
      el("td", {}, Object.entries(f.files).map(([name, url]) =>
        el("a", {href: url, class: "download file", download: `${name.replace(".", `_${f.frame}.`)}`}, name))))));
    showIndex(Number(scrub.value));
  }

  scrub.addEventListener("input", () => {
    following = Number(scrub.value) === Number(scrub.max);
    showIndex(Number(scrub.value));
  });
  let timer = null;
  const stop = () => {
    clearInterval(timer);
    timer = null;
    play.textContent = "Play";
  };
  play.addEventListener("click", () => {
    if (timer) { stop(); return; }
    const fps = Math.min(15, (scene && scene.time && scene.time.fps) || 10);
    play.textContent = "Pause";
    following = false;
    if (Number(scrub.value) >= Number(scrub.max)) scrub.value = "0";
    timer = setInterval(() => {
      const next = Number(scrub.value) + 1;
      if (next > Number(scrub.max)) { stop(); following = true; return; }
      scrub.value = String(next);
      showIndex(next);
    }, 1000 / fps);
  });

  // --- stats: reloaded when a frame finishes (the file is appended before the frame event).
  // One request at a time; a frame that finishes while one is in flight asks for another after
  // it, since the answer in flight may have been read before that frame's line was written (the
  // last frames' points were lost that way on a loaded machine).
  let statsPending = null;
  let statsAgain = false;
  function loadStats() {
    if (statsPending) {
      statsAgain = true;
      return;
    }
    statsAgain = false;
    statsPending = getJson(`${base}/stats`, {signal}).then((rows) => {
      // A frame recomputed after a hard kill appears twice: the last line wins.
      const byFrame = new Map();
      for (const r of rows) byFrame.set(r.frame, r);
      const clean = [...byFrame.values()].sort((a, b) => a.frame - b.frame);
      for (const p of plots) p.setRows(clean);
    }).catch(() => {}).finally(() => {
      statsPending = null;
      if (statsAgain && !signal.aborted) loadStats();
    });
  }

  function logEvent(ev) {
    const data = typeof ev.data === "string" ? ev.data : JSON.stringify(ev.data);
    log.append(el("tr", {class: `ev-${ev.type}`}, el("td", {}, String(ev.id)), el("td", {}, ev.type),
      el("td", {}, el("code", {}, data))));
    while (log.children.length > MAX_LOG_ROWS) log.firstChild.remove();
    const box = log.closest(".log-box");
    if (box) box.scrollTop = box.scrollHeight;
  }

  // Not awaited: three.js loads while the frames and the preview do.
  if (scene) view.setScene(scene);
  const listed = await getJson(`${base}/frames`, {signal}).catch(() => ({frames: []}));
  for (const f of listed.frames) addFrame(f);
  paintFrames();
  loadStats();

  signal.addEventListener("abort", () => {
    stop();
    view.dispose();
    preview.removeAttribute("src");  // before its blob URL goes
    for (const p of previewUrls.values()) p.then((u) => URL.revokeObjectURL(u)).catch(() => {});
  }, {once: true});

  followEvents(id, (ev) => {
    logEvent(ev);
    if (ev.type === "progress") {
      job.progress = ev.data;
      paintHead();
    } else if (ev.type === "frame") {
      if (!frames.has(ev.data.frame)) {
        addFrame(frameFromEvent(ev.data));
        paintFrames();
        loadStats();
      }
    } else if (ev.type === "status") {
      job.status = ev.data.status;
      if (ev.data.error) job.error = ev.data.error;
      paintHead();
      if (isTerminal(job.status)) {
        getJson(base, {signal}).then((j) => { job = j; paintHead(); }).catch(() => {});
        loadStats();
      }
    }
  }, signal).catch((e) => {
    if (!signal.aborted) setNotice(e instanceof ApiError ? e.message : String(e), true);
  });
}
