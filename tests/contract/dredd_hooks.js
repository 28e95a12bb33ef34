// Dredd hooks: api/openapi.yaml's examples made real on a live nbflipd. The example job id is
// replaced by jobs created here (one finished, one to delete, two long ones to delete and cancel
// while they run or wait), and each transaction gets the headers its documented status needs.
// Transactions whose status needs a request the examples do not make (bad input, no token,
// limits) are skipped with the reason printed.
const hooks = require("hooks");
const http = require("http");

const EXAMPLE_ID = "8f14e45fceea167a5a36dedd4bea2543";
const TOKEN = process.env.NBFLIP_CONTRACT_TOKEN;
const jobs = {};
let setupError = null;

/** `body`: an object sent as JSON, or {text, type} sent as it is. */
function request(method, path, body) {
  const url = new URL(path, process.env.NBFLIP_CONTRACT_URL);
  return new Promise((resolve, reject) => {
    const headers = TOKEN ? {Authorization: `Bearer ${TOKEN}`} : {};
    const raw = body && typeof body.text === "string";
    const payload = body ? (raw ? body.text : JSON.stringify(body)) : null;
    if (payload) {
      headers["Content-Type"] = raw ? body.type : "application/json";
      headers["Content-Length"] = Buffer.byteLength(payload);
    }
    const req = http.request(url, {method, headers}, (res) => {
      let data = "";
      res.on("data", (chunk) => (data += chunk));
      res.on("end", () => resolve({status: res.statusCode, headers: res.headers, body: data}));
    });
    req.on("error", reject);
    if (payload) req.write(payload);
    req.end();
  });
}

function scene(name, resolution, frames, output = {}) {
  return {
    name,
    domain: {min: [0, 0, 0], max: [1, 1, 0.25], resolution},
    time: {duration: frames / 30, fps: 30},
    fluids: [{shape: "box", min: [0, 0, 0], max: [0.25, 0.5, 0.25]}],
    output,
  };
}

// The download route answers with the type of the file's extension: one transaction per type.
const FILE_OF_TYPE = {
  "application/octet-stream": "surface.vdb",
  "model/obj": "surface.obj",
  "application/x-ply": "surface.ply",
  "application/x-hdf5": "fields.h5",
  "application/xml": "fields.xmf",
  "image/png": "preview.png",
};

// The dashboard's files answer with the type of their extension: one transaction per type.
const UI_FILE_OF_TYPE = {
  "text/html; charset=utf-8": "index.html",
  "text/css; charset=utf-8": "app.css",
  "text/javascript; charset=utf-8": "js/app.js",
  "application/json": "examples/index.json",
  "image/svg+xml": "favicon.svg",
  "model/obj": "builtin/bunny.obj",
};

// The inputs route answers with the type of the uploaded mesh: one upload per type, each a
// closed tetrahedron.
const INPUT_OF_TYPE = {
  "model/obj": ["tank.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"],
  "model/stl": ["tank.stl", ["solid t", ...[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]].map((f) =>
    ["facet normal 0 0 0", "outer loop", ...f.map((i) => `vertex ${[[0, 0, 0], [1, 0, 0], [0, 1, 0],
      [0, 0, 1]][i].join(" ")}`), "endloop", "endfacet"].join("\n")), "endsolid t", ""].join("\n")],
  "application/x-ply": ["tank.ply", ["ply", "format ascii 1.0", "element vertex 4", "property float x",
    "property float y", "property float z", "element face 4", "property list uchar int vertex_indices",
    "end_header", "0 0 0", "1 0 0", "0 1 0", "0 0 1", "3 0 2 1", "3 0 1 3", "3 0 3 2", "3 1 2 3", ""].join("\n")],
};

/** The scene as multipart, with one part per mesh named as the scene names it. */
function multipart(sceneBody, meshes) {
  const boundary = "nbflip-contract-boundary";
  const part = (name, type, text) => `--${boundary}\r\nContent-Disposition: form-data; name="${name}"; ` +
    `filename="${name}"\r\nContent-Type: ${type}\r\n\r\n${text}\r\n`;
  const text = part("scene", "application/json", JSON.stringify(sceneBody)) +
    meshes.map(([name, mesh]) => part(name, "application/octet-stream", mesh)).join("") + `--${boundary}--\r\n`;
  return {text, type: `multipart/form-data; boundary=${boundary}`};
}

async function submit(body, meshes = []) {
  const res = await request("POST", "/v1/jobs", meshes.length ? multipart(body, meshes) : body);
  if (res.status !== 201) throw new Error(`submit ${body.name}: ${res.status} ${res.body}`);
  return JSON.parse(res.body).id;
}

async function waitFor(id, status) {
  for (let i = 0; i < 600; ++i) {
    const res = await request("GET", `/v1/jobs/${id}`);
    const job = JSON.parse(res.body);
    if (job.status === status) return;
    if (["failed", "cancelled"].includes(job.status) && job.status !== status)
      throw new Error(`job ${id} ended ${job.status}: ${job.error}`);
    await new Promise((r) => setTimeout(r, 100));
  }
  throw new Error(`job ${id} did not reach ${status}`);
}

hooks.beforeAll(async (transactions, done) => {
  try {
    // One worker: the finished jobs first, then one long job runs while the other waits.
    jobs.done = await submit(scene("contract_done", 8, 2, {fields_h5: true, particles_h5: true}));
    jobs.ply = await submit(scene("contract_ply", 8, 1, {surface_mesh: "ply"}));
    jobs.doomed = await submit(scene("contract_delete", 8, 1));
    const uploads = Object.values(INPUT_OF_TYPE);
    jobs.uploads = await submit({...scene("contract_uploads", 8, 1), obstacles: uploads.map(([name], i) =>
      ({shape: "mesh", mesh: name, transform: {translate: [0.5 + 0.15 * i, 0.1, 0.05], scale: 0.1}}))}, uploads);
    for (const id of [jobs.done, jobs.ply, jobs.doomed, jobs.uploads]) await waitFor(id, "succeeded");
    jobs.running = await submit(scene("contract_running", 32, 3000));
    jobs.queued = await submit(scene("contract_queued", 32, 3000));
    await waitFor(jobs.running, "running");
    const file = await request("GET", `/v1/jobs/${jobs.done}/frames/0/surface.obj`);
    jobs.etag = file.headers.etag;
    const input = await request("GET", `/v1/jobs/${jobs.uploads}/inputs/tank.obj`);
    jobs.inputEtag = input.headers.etag;
  } catch (e) {
    setupError = String(e);
    hooks.log(`setup failed: ${setupError}`);
  }
  done();
});

function skip(transaction, reason) {
  transaction.skip = true;
  hooks.log(`skip ${transaction.name}: ${reason}`);
}

hooks.beforeEach((transaction) => {
  if (setupError) {
    transaction.fail = `the hooks' setup failed: ${setupError}`;
    return;
  }
  const status = Number(transaction.expected.statusCode);
  const method = transaction.request.method;
  const path = transaction.origin.resourceName;
  const headers = transaction.request.headers;
  const type = transaction.origin.actionName;
  if (headers["Content-Type"] && headers["Content-Type"].startsWith("multipart/form-data")) {
    return skip(transaction, "Dredd cannot build a multipart body (the JSON scene body is tested)");
  }
  let id = jobs.done;
  const expectedType = transaction.expected.headers["Content-Type"];
  if (path.endsWith("/{file}") && FILE_OF_TYPE[expectedType]) {
    const file = FILE_OF_TYPE[expectedType];
    if (file.endsWith(".ply")) id = jobs.ply;
    transaction.request.uri = transaction.request.uri.replace(/[^/]+$/, file);
    transaction.fullPath = transaction.fullPath.replace(/[^/]+$/, file);
  }
  const files = path.endsWith("/{file}") || path.endsWith("/inputs/{name}");
  if (path.endsWith("/inputs/{name}")) {
    id = jobs.uploads;
    const [name] = INPUT_OF_TYPE[expectedType] || INPUT_OF_TYPE["model/obj"];
    transaction.request.uri = transaction.request.uri.replace(/[^/]+$/, name);
    transaction.fullPath = transaction.fullPath.replace(/[^/]+$/, name);
  }
  if (path === "/ui/{path}" && UI_FILE_OF_TYPE[expectedType]) {
    const file = UI_FILE_OF_TYPE[expectedType];
    transaction.request.uri = transaction.request.uri.replace(/\/ui\/.*$/, `/ui/${file}`);
    transaction.fullPath = transaction.fullPath.replace(/\/ui\/.*$/, `/ui/${file}`);
  }
  if (method === "DELETE") id = status === 202 ? jobs.running : jobs.doomed;
  if (path.endsWith("/cancel")) id = jobs.queued;
  transaction.request.uri = transaction.request.uri.replace(EXAMPLE_ID, id);
  transaction.fullPath = transaction.fullPath.replace(EXAMPLE_ID, id);
  if (TOKEN && transaction.expected.statusCode !== "401") headers.Authorization = `Bearer ${TOKEN}`;

  delete headers.Range;
  delete headers["If-None-Match"];
  delete headers["Last-Event-ID"];
  if (files) {
    if (status === 206) headers.Range = "bytes=0-9";
    if (status === 304) headers["If-None-Match"] = path.endsWith("/{file}") ? jobs.etag : jobs.inputEtag;
  }
  if (method === "POST" && path === "/v1/jobs") {
    // 201 creates the job, 200 repeats it under the same key: the idempotent replay.
    if (status === 201 || status === 200) headers["Idempotency-Key"] = "contract-test-submission";
  }
  const runnable =
    (status >= 200 && status < 300) || (status === 304 && files);
  if (!runnable) {
    skip(transaction, `status ${status} needs a failing request (${type}); the server tests cover it`);
  }
});
