// The dashboard (web/) in Debian's Chromium, headless, against real nbflipd daemons started here
// on ephemeral loopback ports with scratch data dirs: submit through the form and watch the job
// finish live, its preview, 3D view, plots and downloads; inline scene problems; cancel; a token;
// a hostile job name. Screenshots of the three pages go to NBFLIP_SCREENSHOTS.
//   NBFLIPD=build/server/nbflipd NBFLIP_BROWSER_DEPS=build/browser-tests node dashboard.test.mjs
import {test, before, after} from "node:test";
import assert from "node:assert/strict";
import {spawn} from "node:child_process";
import {createRequire} from "node:module";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";

const CHROMIUM = process.env.CHROMIUM || "/usr/bin/chromium";
if (!fs.existsSync(CHROMIUM)) {
  console.log(`SKIP: ${CHROMIUM} is not installed (apt-get install chromium; scripts/setup.sh does)`);
  process.exit(77);
}
const NBFLIPD = process.env.NBFLIPD;
const DEPS = process.env.NBFLIP_BROWSER_DEPS;
const SHOTS = process.env.NBFLIP_SCREENSHOTS || path.join(os.tmpdir(), "nbflip-browser-screenshots");
assert.ok(NBFLIPD && fs.existsSync(NBFLIPD), `NBFLIPD must name the nbflipd binary (got ${NBFLIPD})`);
assert.ok(DEPS, "NBFLIP_BROWSER_DEPS must name the folder tests/browser/install.sh filled");
const puppeteer = createRequire(path.join(DEPS, "package.json"))("puppeteer-core");

const TOKEN = "browser-test-token-5f1c";
const daemons = [];
let browser;
let open;  // the daemon without a token, shared by the tests

/** nbflipd on an ephemeral loopback port with a scratch data dir; resolves once it listens. */
async function startDaemon({token} = {}) {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), "nbflip-browser-"));
  const args = ["--listen", "127.0.0.1:0", "--data-dir", path.join(dir, "data"), "--workers", "1",
    "--threads-per-job", "1"];
  if (token) {
    fs.writeFileSync(path.join(dir, "token"), token);
    args.push("--token-file", path.join(dir, "token"));
  }
  const env = {...process.env};
  delete env.NBFLIP_TOKEN;  // the token, if any, is this function's
  const proc = spawn(NBFLIPD, args, {stdio: ["ignore", "ignore", "pipe"], env});
  const d = {proc, dir, log: ""};
  daemons.push(d);
  d.port = await new Promise((resolve, reject) => {
    proc.stderr.on("data", (chunk) => {
      d.log += chunk;
      const m = /"msg":"listening".*?"port":(\d+)|"port":(\d+).*?"msg":"listening"/.exec(d.log);
      if (m) resolve(Number(m[1] || m[2]));
    });
    proc.on("exit", (code) => reject(new Error(`nbflipd exited ${code}:\n${d.log}`)));
    setTimeout(() => reject(new Error(`nbflipd did not start:\n${d.log}`)), 30000);
  });
  d.url = `http://127.0.0.1:${d.port}`;
  d.api = async (p, options = {}) => {
    const headers = {...(options.headers || {})};
    if (token) headers.Authorization = `Bearer ${token}`;
    const res = await fetch(d.url + p, {...options, headers});
    const type = res.headers.get("content-type") || "";
    return {status: res.status, headers: res.headers, body: type.includes("json") ? await res.json() : await res.text()};
  };
  return d;
}

function scene(name, {resolution = 12, frames = 4, fps = 20, output = {}} = {}) {
  return {
    name,
    domain: {min: [0, 0, 0], max: [1, 1, 0.5], resolution},
    time: {duration: frames / fps, fps},
    fluids: [{shape: "box", min: [0, 0, 0], max: [0.4, 0.6, 0.5]}],
    output: {surface_vdb: false, surface_mesh: "obj", preview_png: true, checkpoint_every: 0, ...output},
  };
}

async function submitByApi(d, body) {
  const r = await d.api("/v1/jobs", {method: "POST", headers: {"Content-Type": "application/json"},
    body: JSON.stringify(body)});
  assert.equal(r.status, 201, JSON.stringify(r.body));
  return r.body.id;
}

/** A page that accepts confirm() and records every dialog, page error and CSP refusal. */
async function openPage() {
  const page = await browser.newPage();
  await page.setViewport({width: 1400, height: 1000});
  page.dialogs = [];
  page.problems = [];
  page.urls = [];
  page.on("dialog", (dialog) => {
    page.dialogs.push({type: dialog.type(), message: dialog.message()});
    if (dialog.type() === "confirm") dialog.accept(); else dialog.dismiss();
  });
  page.on("pageerror", (e) => page.problems.push(`page error: ${e.message}`));
  page.on("console", (m) => {
    // A 401 answer is logged as a failed resource; it is how the token prompt starts.
    if (m.type() === "error" && !/status of (401|422)/.test(m.text())) page.problems.push(`console: ${m.text()}`);
  });
  page.on("request", (r) => page.urls.push(r.url()));
  return page;
}

async function shot(page, name) {
  fs.mkdirSync(SHOTS, {recursive: true});
  await page.screenshot({path: path.join(SHOTS, name), fullPage: true});
}

/**
 * What the 3D view's canvas shows: how many colours, how many pixels of the liquid's blue and of
 * the obstacles' sand colour (the dark background and the grey domain box are neither).
 */
const viewPixels = (page) => page.evaluate(() => {
  const c = document.querySelector("#view3d");
  const copy = document.createElement("canvas");
  copy.width = c.width;
  copy.height = c.height;
  const g = copy.getContext("2d");
  g.drawImage(c, 0, 0);
  const d = g.getImageData(0, 0, copy.width, copy.height).data;
  const colours = new Set();
  let blue = 0;
  let sand = 0;
  for (let i = 0; i < d.length; i += 4) {
    colours.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
    if (d[i + 2] > d[i] + 60 && d[i + 2] > 120) blue += 1;
    if (d[i] > d[i + 2] + 30 && d[i + 1] > d[i + 2] + 10) sand += 1;
  }
  return {colours: colours.size, blue, sand, total: d.length / 4,
    message: document.querySelector("#view3d-message").textContent};
});

const jobIdOf = (page) => page.evaluate(() => (/^#\/jobs\/([0-9a-f]{32})$/.exec(location.hash) || [])[1]);

before(async () => {
  browser = await puppeteer.launch({
    executablePath: CHROMIUM,
    headless: true,
    // --no-sandbox: CI runs as root. WebGL without a GPU is SwiftShader: asked for explicitly,
    // since Chromium has been narrowing when it falls back to it on its own.
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
      "--ignore-gpu-blocklist", "--window-size=1400,1000"],
  });
  open = await startDaemon();
});

after(async () => {
  // The daemons first: a browser that fails to close must not leave them running.
  for (const d of daemons) {
    if (d.proc.exitCode === null && d.proc.signalCode === null) {
      d.proc.kill("SIGTERM");
      await new Promise((r) => d.proc.on("exit", r));
    }
    fs.rmSync(d.dir, {recursive: true, force: true});
  }
  if (browser) await browser.close();
});
// However the run ends (an uncaught error, a hung hook), no daemon outlives it.
process.on("exit", () => {
  for (const d of daemons) {
    if (d.proc.exitCode === null) d.proc.kill("SIGKILL");
  }
});


test("the pages come with the security headers", async () => {
  for (const p of ["/", "/ui/js/app.js", "/ui/app.css"]) {
    const r = await open.api(p);
    assert.equal(r.status, 200, p);
    const csp = r.headers.get("content-security-policy");
    assert.match(csp, /default-src 'self'/);
    assert.match(csp, /script-src 'self'/);
    assert.doesNotMatch(csp, /unsafe-inline|unsafe-eval/);
    assert.equal(r.headers.get("x-content-type-options"), "nosniff");
    assert.equal(r.headers.get("x-frame-options"), "DENY");
  }
});

test("submit an example through the form and watch it finish live", async () => {
  const page = await openPage();
  await page.goto(`${open.url}/`);
  await page.waitForSelector("#jobs");
  await page.click('nav a[data-nav="submit"]');
  await page.waitForSelector('#example option[value="quick_splash"]');
  await page.select("#example", "quick_splash");
  await page.waitForFunction(() => document.querySelector("#scene").value.includes('"quick_splash"'));
  // Set once before the submit: a reload would lose it.
  await page.evaluate(() => { window.sameDocument = true; });
  await page.click("#submit-job");
  await page.waitForFunction(() => /^#\/jobs\/[0-9a-f]{32}$/.test(location.hash), {timeout: 20000});
  const id = await jobIdOf(page);
  // Progress while it runs, then 100% and succeeded, all from the event stream.
  const seen = new Set();
  const deadline = Date.now() + 180000;
  let state;
  for (;;) {
    state = await page.evaluate(() => ({
      status: document.querySelector("#job-status .status")?.dataset.status,
      value: document.querySelector(".job-progress progress")?.value,
      label: document.querySelector(".job-progress .pct")?.textContent,
    }));
    seen.add(state.status);
    if (state.status === "succeeded" || Date.now() > deadline) break;
    await new Promise((r) => setTimeout(r, 100));
  }
  assert.equal(state.status, "succeeded", `the page shows ${JSON.stringify(state)}`);
  assert.equal(state.value, 1);
  assert.equal(state.label, "100%");
  assert.ok(seen.has("running") || seen.has("queued"), `statuses seen: ${[...seen]}`);
  assert.equal(await page.evaluate(() => window.sameDocument), true, "the page was reloaded");

  const frames = (await open.api(`/v1/jobs/${id}/frames`)).body.frames;
  const last = frames[frames.length - 1];
  assert.ok(frames.length >= 10, `frames: ${frames.length}`);

  // The preview of the newest frame.
  await page.waitForFunction((n) => {
    const img = document.querySelector("#preview");
    return img && img.complete && img.naturalWidth > 0 && img.dataset.frame === String(n);
  }, {timeout: 20000}, last.frame);

  // The 3D view drew the newest frame's surface: the liquid's blue over the dark background.
  await page.waitForFunction((n) => document.querySelector("#view3d")?.dataset.frame === String(n),
    {timeout: 30000}, last.frame);
  const pixels = await viewPixels(page);
  assert.ok(pixels.colours > 20, `the 3D view is one colour: ${JSON.stringify(pixels)}`);
  assert.ok(pixels.blue > pixels.total * 0.005, `no liquid drawn: ${JSON.stringify(pixels)}`);

  // Every plot has a point per stats line.
  const stats = (await open.api(`/v1/jobs/${id}/stats`)).body;
  await page.waitForFunction((n) => [...document.querySelectorAll("canvas.plot")]
    .every((c) => Number(c.dataset.points) >= n), {timeout: 20000}, stats.length);
  const points = await page.evaluate(() => [...document.querySelectorAll("canvas.plot")]
    .map((c) => Number(c.dataset.points)));
  assert.equal(points.length, 5);
  // liquid volume plots two series (liquid and target)
  assert.deepEqual(points, [stats.length, 2 * stats.length, stats.length, stats.length, stats.length]);

  // A download link returns the file.
  const href = await page.evaluate((n) => [...document.querySelectorAll("#downloads a.file")]
    .find((a) => a.textContent === "surface.obj" && a.getAttribute("href").includes(`/frames/${n}/`))
    ?.getAttribute("href"), last.frame);
  assert.equal(href, `/v1/jobs/${id}/frames/${last.frame}/surface.obj`);
  const file = await open.api(href);
  assert.equal(file.status, 200);
  assert.equal(file.headers.get("content-type"), "model/obj");
  assert.match(file.body, /^v /m);

  // The scene as the daemon runs it, and the event log.
  const sceneText = await page.$eval("#scene-text", (e) => e.textContent);
  assert.equal(JSON.parse(sceneText).name, "quick_splash");
  const logRows = await page.$$eval("#event-log tr", (rows) => rows.map((r) => r.className));
  assert.ok(logRows.includes("ev-frame") && logRows.includes("ev-status"), logRows.join(","));

  await shot(page, "job.png");

  // The queue shows it finished at 100%.
  await page.click('nav a[data-nav="queue"]');
  await page.waitForSelector(`#jobs tr[data-id="${id}"] .status[data-status="succeeded"]`);
  assert.equal(await page.$eval(`#jobs tr[data-id="${id}"] progress`, (p) => p.value), 1);
  assert.equal(await page.evaluate(() => window.sameDocument), true);
  assert.deepEqual(page.problems, []);
  await page.close();
});

test("a scene with two errors shows both beside their lines and queues nothing", async () => {
  const before = (await open.api("/v1/jobs")).body.count;
  const page = await openPage();
  await page.goto(`${open.url}/#/submit`);
  await page.waitForSelector("#scene");
  const text = JSON.stringify({
    name: "two_errors",
    domain: {min: [0, 0, 0], max: [1, 1, 1], resolution: -4},
    time: {duration: 1, fps: 30, colour: "blue"},
    fluids: [{shape: "box", min: [0, 0, 0], max: [0.5, 0.5, 0.5]}],
  }, null, 2);
  await page.$eval("#scene", (e, t) => { e.value = t; }, text);
  await page.click("#submit-job");
  await page.waitForSelector("#problems li.problem");
  const problems = await page.$$eval("#problems li.problem", (items) =>
    items.map((li) => ({pointer: li.dataset.pointer, line: Number(li.dataset.line),
      text: li.textContent})));
  assert.deepEqual(problems.map((p) => p.pointer).sort(), ["/domain/resolution", "/time/colour"]);
  const lines = text.split("\n");
  for (const p of problems) {
    const key = p.pointer.split("/").pop();
    assert.ok(lines[p.line - 1].includes(`"${key}"`), `line ${p.line} is ${lines[p.line - 1]}`);
  }
  // In the annotated scene each note follows its line.
  const notes = await page.$$eval("#annotated li", (items) => items.map((li) => ({
    cls: li.className, text: li.textContent, number: li.value})));
  for (const key of ["resolution", "colour"]) {
    const at = notes.findIndex((n) => n.cls === "bad" && n.text.includes(`"${key}"`));
    assert.ok(at >= 0, `no marked line for ${key}`);
    // The number shown beside the line is its line in the text.
    assert.equal(notes[at].number, problems.find((p) => p.pointer.endsWith(key)).line);
    assert.equal(notes[at + 1].cls, "note");
    assert.match(notes[at + 1].text, new RegExp(key));
  }
  assert.match(await page.$eval("#problems h2", (h) => h.textContent), /2 problems; nothing was queued/);
  assert.equal((await open.api("/v1/jobs")).body.count, before, "a job was queued");
  await shot(page, "submit.png");
  assert.deepEqual(page.problems, []);
  await page.close();
});

test("a scene with an uploaded mesh goes as multipart, is queued and its mesh is drawn", async () => {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), "nbflip-mesh-"));
  const obj = path.join(dir, "block.obj");
  // A closed unit cube, 12 triangles.
  fs.writeFileSync(obj, ["v 0 0 0", "v 1 0 0", "v 1 1 0", "v 0 1 0", "v 0 0 1", "v 1 0 1", "v 1 1 1",
    "v 0 1 1", "f 1 3 2", "f 1 4 3", "f 5 6 7", "f 5 7 8", "f 1 2 6", "f 1 6 5", "f 4 7 3", "f 4 8 7",
    "f 1 5 8", "f 1 8 4", "f 2 3 7", "f 2 7 6", ""].join("\n"));
  // And a tetrahedron as ASCII STL: the view reads each format the daemon accepts.
  const stl = path.join(dir, "wedge.stl");
  const corner = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]];
  fs.writeFileSync(stl, ["solid wedge", ...[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]].map((f) =>
    ["facet normal 0 0 0", "outer loop", ...f.map((i) => `vertex ${corner[i].join(" ")}`), "endloop",
      "endfacet"].join("\n")), "endsolid wedge", ""].join("\n"));
  const body = scene("uploaded_block", {frames: 1});
  body.obstacles = [{shape: "mesh", mesh: "block.obj", transform: {translate: [0.6, 0, 0.1], scale: 0.3}},
    {shape: "mesh", mesh: "wedge.stl", transform: {translate: [0.1, 0.7, 0.1], scale: 0.2}}];
  const page = await openPage();
  await page.goto(`${open.url}/#/submit`);
  await page.waitForSelector("#scene");
  await page.$eval("#scene", (e, t) => { e.value = t; }, JSON.stringify(body, null, 2));
  const input = await page.$("#mesh-files");
  await input.uploadFile(obj, stl);
  await page.waitForFunction(() => document.querySelector("#mesh-list").textContent.includes("wedge.stl"));
  await page.click("#submit-job");
  await page.waitForFunction(() => /^#\/jobs\/[0-9a-f]{32}$/.test(location.hash), {timeout: 20000})
    .catch(async (e) => {
      throw new Error(`${e.message}: ${await page.$eval("#outcome", (o) => o.textContent)}`);
    });
  const id = await jobIdOf(page);
  const job = (await open.api(`/v1/jobs/${id}`)).body;
  assert.equal(job.name, "uploaded_block");
  // The view draws the uploaded meshes (read back from the daemon) with the newest frame. The
  // page may not have built the job page yet when this first looks: a predicate that threw on
  // the missing element stopped puppeteer's polling for good (the flake this test had).
  const frames = () => open.api(`/v1/jobs/${id}/frames`).then((r) => r.body.frames);
  await page.waitForFunction(() => document.querySelector("#view3d")?.dataset.obstacles === "2",
    {timeout: 60000}).catch(async (e) => {
    const seen = await page.evaluate(() => document.querySelector("#view3d-message")?.textContent);
    throw new Error(`${e.message}: the view says ${JSON.stringify(seen)}; ${page.problems}`);
  });
  await page.waitForSelector('#job-status .status[data-status="succeeded"]', {timeout: 60000});
  const last = (await frames()).at(-1).frame;
  await page.waitForFunction((n) => document.querySelector("#view3d").dataset.frame === String(n),
    {timeout: 30000}, last);
  assert.doesNotMatch(await page.$eval("#view3d-message", (m) => m.textContent), /not drawn/);
  const pixels = await viewPixels(page);
  assert.ok(pixels.sand > pixels.total * 0.002, `the uploaded mesh is not drawn: ${JSON.stringify(pixels)}`);
  // It came through the inputs route, with the bytes uploaded.
  const served = await open.api(`/v1/jobs/${id}/inputs/block.obj`);
  assert.equal(served.status, 200);
  assert.equal(served.body, fs.readFileSync(obj, "utf8"));
  for (const name of ["block.obj", "wedge.stl"])
    assert.ok(page.urls.some((u) => u.endsWith(`/v1/jobs/${id}/inputs/${name}`)), `${name} was not read back`);
  await shot(page, "job-uploaded-mesh.png");
  fs.rmSync(dir, {recursive: true, force: true});
  assert.deepEqual(page.problems, []);
  await page.close();
});

test("a job named like markup shows as text", async () => {
  const name = "<img src=x onerror=alert(1)>";
  const id = await submitByApi(open, scene(name, {frames: 1}));
  const page = await openPage();
  await page.goto(`${open.url}/`);
  await page.waitForSelector(`#jobs tr[data-id="${id}"]`);
  assert.equal(await page.$eval(`#jobs tr[data-id="${id}"] a.job-name`, (a) => a.textContent), name);
  assert.equal(await page.$$eval("#jobs img", (imgs) => imgs.length), 0);
  await page.click(`#jobs tr[data-id="${id}"] a.job-name`);
  await page.waitForFunction((n) => document.querySelector("#job-name")?.textContent === n, {}, name);
  assert.equal(await page.$$eval("#job-name img, .page-head img", (imgs) => imgs.length), 0);
  await page.waitForSelector("#scene-text");
  await new Promise((r) => setTimeout(r, 300));
  assert.deepEqual(page.dialogs.filter((d) => d.type === "alert"), []);

  // Delete, confirmed on the queue page: the row goes, and so does the job.
  await page.click('nav a[data-nav="queue"]');
  await page.waitForSelector(`#jobs tr[data-id="${id}"] .status[data-status="succeeded"]`);
  await page.click(`#jobs tr[data-id="${id}"] button.delete`);
  await page.waitForFunction((i) => !document.querySelector(`#jobs tr[data-id="${i}"]`), {timeout: 20000}, id);
  const confirms = page.dialogs.filter((d) => d.type === "confirm");
  assert.equal(confirms.length, 1);
  assert.ok(confirms[0].message.includes(name), confirms[0].message);
  assert.equal((await open.api(`/v1/jobs/${id}`)).status, 404);
  assert.deepEqual(page.problems, []);
  await page.close();
});

// A stream that ends (here by a cancel from elsewhere) reloads the list; leaving the queue while
// that reload is in flight aborts it, which must not surface as an uncaught AbortError. The list
// requests are held from the moment the job runs, so the reload is always in flight when the
// page is left.
test("leaving the queue while it reloads after a job ended raises no page error", async () => {
  const id = await submitByApi(open, scene("left_mid_reload", {resolution: 16, frames: 600, fps: 60}));
  const page = await openPage();
  await page.setRequestInterception(true);
  let hold = false;
  const held = [];
  page.on("request", (r) => {
    if (hold && r.method() === "GET" && new URL(r.url()).pathname === "/v1/jobs") held.push(r);
    else r.continue();
  });
  await page.goto(`${open.url}/`);
  const row = `#jobs tr[data-id="${id}"]`;
  await page.waitForFunction((sel) => document.querySelector(`${sel} .status`)?.dataset.status === "running",
    {timeout: 120000}, row);
  hold = true;
  assert.equal((await open.api(`/v1/jobs/${id}/cancel`, {method: "POST"})).status, 202);
  // The stream's status event paints the row; its end then asks for the list.
  await page.waitForSelector(`${row} .status[data-status="cancelled"]`, {timeout: 30000});
  const deadline = Date.now() + 10000;
  while (!held.length && Date.now() < deadline) await new Promise((r) => setTimeout(r, 50));
  assert.ok(held.length > 0, "no list request after the stream ended");
  await page.click('nav a[data-nav="submit"]');
  await page.waitForSelector("#submit-form");
  await new Promise((r) => setTimeout(r, 500));
  for (const r of held) await r.continue().catch(() => {});  // aborted by the page already
  await new Promise((r) => setTimeout(r, 300));
  assert.deepEqual(page.problems, []);
  await page.close();
});

test("cancel from the queue stops a running job", async () => {
  // One that finishes first (one worker), for the status filter below, whatever ran before.
  await submitByApi(open, scene("short_run", {frames: 1}));
  // Long enough to be cancelled mid-run: 600 frames.
  const id = await submitByApi(open, scene("long_run", {resolution: 16, frames: 600, fps: 60}));
  const page = await openPage();
  await page.goto(`${open.url}/`);
  const row = `#jobs tr[data-id="${id}"]`;
  // Live progress from the stream: the bar moves while the row says running.
  await page.waitForFunction((sel) => document.querySelector(`${sel} .status`)?.dataset.status === "running" &&
    document.querySelector(`${sel} progress`).value > 0, {timeout: 120000}, row);
  await shot(page, "queue.png");
  await page.click(`${row} button.cancel`);
  await page.waitForSelector(`${row} .status[data-status="cancelled"]`, {timeout: 30000});
  assert.equal(page.dialogs.filter((d) => d.type === "confirm").length, 1);
  assert.match(page.dialogs[0].message, /long_run/);
  const job = (await open.api(`/v1/jobs/${id}`)).body;
  assert.equal(job.status, "cancelled");
  // The node column: the node that ran it (DESIGN.md section 7), a dash when there is none.
  assert.equal(await page.$eval(`${row} td.node`, (td) => td.textContent), job.node || "—");
  const frames = (await open.api(`/v1/jobs/${id}/frames`)).body.count;
  assert.ok(frames < 601, `frames: ${frames}`);
  await new Promise((r) => setTimeout(r, 500));
  assert.equal((await open.api(`/v1/jobs/${id}/frames`)).body.count, frames, "frames kept coming");

  // The status filter lists only the jobs with that status.
  await page.select("#status-filter", "cancelled");
  await page.waitForFunction(() => [...document.querySelectorAll("#jobs .status")]
    .every((s) => s.dataset.status === "cancelled"));
  assert.ok(await page.$(row));
  await page.select("#status-filter", "succeeded");
  await page.waitForFunction((sel) => !document.querySelector(sel), {}, row);
  const statuses = await page.$$eval("#jobs .status", (all) => all.map((s) => s.dataset.status));
  assert.ok(statuses.length > 0 && statuses.every((s) => s === "succeeded"), statuses.join(","));
  assert.deepEqual(page.problems, []);
  await page.close();
});

test("with a token required the page asks for it once and then works", async () => {
  const locked = await startDaemon({token: TOKEN});
  const id = await submitByApi(locked, scene("behind_token", {frames: 1}));
  const page = await openPage();
  await page.goto(`${locked.url}/`);
  await page.waitForSelector("#token-dialog[open]");
  assert.equal(await page.$$eval("#jobs tr", (r) => r.length), 0);
  await page.type("#token-input", "wrong-token");
  await page.click("#token-form button");
  await page.waitForFunction(() => document.querySelector("#token-error").textContent.includes("not accepted"));
  assert.ok(await page.$("#token-dialog[open]"));
  await page.$eval("#token-input", (e) => { e.value = ""; });
  await page.type("#token-input", TOKEN);
  await page.click("#token-form button");
  await page.waitForSelector(`#jobs tr[data-id="${id}"]`);
  assert.equal(await page.$("#token-dialog[open]"), null);
  // The job page's stream, images and mesh go through fetch with the header too.
  await page.click(`#jobs tr[data-id="${id}"] a.job-name`);
  await page.waitForSelector('#job-status .status[data-status="succeeded"]', {timeout: 60000});
  await page.waitForFunction(() => document.querySelector("#preview").naturalWidth > 0, {timeout: 20000})
    .catch(async (e) => {
      console.log(page.problems, await page.evaluate(() => [document.querySelector("#preview").outerHTML,
        document.querySelector("#frame-label").textContent, document.querySelector("#downloads").textContent]));
      throw e;
    });
  // A download that fails (here answered 404 on its way) says so, and raises no page error.
  const href = await page.$eval("#downloads a.download", (a) => a.getAttribute("href"));
  await page.setRequestInterception(true);
  const gone = (r) => {
    if (new URL(r.url()).pathname !== href) return r.continue();
    return r.respond({status: 404, contentType: "application/problem+json",
      body: JSON.stringify({title: "Not Found", status: 404, detail: "no such file"})});
  };
  page.on("request", gone);
  await page.click("#downloads a.download");
  await page.waitForFunction(() => document.querySelector("#notice").textContent.includes("download failed: no such file"));
  page.off("request", gone);
  await page.setRequestInterception(false);
  page.problems = page.problems.filter((p) => !/status of 404/.test(p));  // the answer's own log line
  // Kept for the session: a reload does not ask again.
  await page.reload();
  await page.waitForSelector("#job-name");
  await page.waitForFunction(() => document.querySelector("#job-name").textContent === "behind_token");
  assert.equal(await page.$("#token-dialog[open]"), null);
  assert.deepEqual(page.urls.filter((u) => u.includes(TOKEN)), [], "the token went into a URL");
  assert.deepEqual(page.problems, []);
  await page.close();
});
