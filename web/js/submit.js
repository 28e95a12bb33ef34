// Submit a scene: typed or pasted, read from a file, or one of the shipped examples; mesh files
// go along as multipart parts named by their file names. The daemon validates; its 422 problems
// are shown beside the lines their JSON pointers name, and nothing is queued.
import {getJson, request} from "./api.js";
import {el} from "./dom.js";
import {pointerLines, lineOf} from "./jsonpointer.js";

export async function submitPage(main, {signal}) {
  const examples = el("select", {id: "example", "aria-label": "example scene"},
    el("option", {value: ""}, "— an example scene —"));
  const sceneFile = el("input", {type: "file", id: "scene-file", accept: ".json,application/json"});
  const area = el("textarea", {id: "scene", spellcheck: "false", rows: "24", "aria-label": "scene JSON",
    placeholder: '{"name": "my_scene", "domain": {...}, ...}'});
  const meshFiles = el("input", {type: "file", id: "mesh-files", multiple: true, accept: ".obj,.stl,.ply"});
  const meshList = el("ul", {class: "mesh-list", id: "mesh-list"});
  const submit = el("button", {type: "submit", id: "submit-job", class: "primary"}, "Submit");
  const outcome = el("div", {id: "outcome", role: "alert"});
  const form = el("form", {id: "submit-form", class: "submit"},
    el("div", {class: "row"}, el("label", {}, "Start from ", examples),
      el("label", {}, "or a scene file ", sceneFile)),
    area,
    el("div", {class: "row"}, el("label", {}, "Mesh files ", meshFiles),
      el("span", {class: "muted"}, 'a scene names an uploaded mesh by its file name: "mesh": "tank.obj"')),
    meshList,
    el("div", {class: "row"}, submit),
    outcome);
  main.append(el("div", {class: "page-head"}, el("h1", {}, "Submit a scene")), form);

  meshFiles.addEventListener("change", () => {
    meshList.replaceChildren(...[...meshFiles.files].map((f) =>
      el("li", {}, el("code", {}, f.name), ` (${Math.ceil(f.size / 1024)} KiB)`)));
  });
  sceneFile.addEventListener("change", async () => {
    if (sceneFile.files.length) area.value = await sceneFile.files[0].text();
    examples.value = "";
  });
  examples.addEventListener("change", async () => {
    if (!examples.value) return;
    const res = await fetch(`/ui/examples/${encodeURIComponent(examples.value)}.json`, {signal});
    area.value = await res.text();
  });

  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    outcome.replaceChildren();
    submit.disabled = true;
    try {
      await send(area.value, [...meshFiles.files], outcome, signal);
    } finally {
      submit.disabled = false;
    }
  });

  try {
    const list = await getJson("/ui/examples/index.json", {signal});
    for (const name of list.examples) examples.append(el("option", {value: name}, name));
  } catch {
    examples.disabled = true;
  }
}

async function send(text, meshes, outcome, signal) {
  let body = text;
  const headers = {};
  if (meshes.length) {
    body = new FormData();
    body.append("scene", new Blob([text], {type: "application/json"}), "scene.json");
    for (const f of meshes) body.append(f.name, f, f.name);
  } else {
    headers["Content-Type"] = "application/json";
  }
  let res;
  try {
    res = await request("/v1/jobs", {method: "POST", body, headers, signal});
  } catch (e) {
    outcome.append(el("p", {class: "error"}, `The daemon could not be reached: ${e.message}`));
    return;
  }
  const answer = await res.json().catch(() => ({}));
  if (res.status === 201 || res.status === 200) {
    window.location.hash = `#/jobs/${answer.id}`;
    return;
  }
  if (res.status === 422 && Array.isArray(answer.errors)) {
    showProblems(text, answer, outcome);
    return;
  }
  outcome.append(el("p", {class: "error problem-detail"}, `${res.status}: ${answer.detail || res.statusText}`));
}

/** The problems as a list, then the scene with each problem under the line it is about. */
function showProblems(text, problem, outcome) {
  const lines = pointerLines(text);
  const byLine = new Map();
  const items = problem.errors.map((p) => {
    const line = lineOf(lines, p.pointer);
    if (!byLine.has(line)) byLine.set(line, []);
    byLine.get(line).push(p);
    return el("li", {class: "problem", dataset: {pointer: p.pointer, line: String(line)}},
      el("span", {class: "line-no"}, `line ${line}`), " ",
      el("code", {class: "pointer"}, p.pointer || "(document)"), " ",
      el("span", {class: "reason"}, p.reason));
  });
  const count = problem.error_count || problem.errors.length;
  const annotated = el("ol", {class: "annotated", id: "annotated"});
  text.split("\n").forEach((content, n) => {
    const found = byLine.get(n + 1);
    // value: the notes between the lines are list items too, and must not shift the numbers.
    annotated.append(el("li", {class: found ? "bad" : "", value: String(n + 1)},
      el("code", {}, content || " ")));
    for (const p of found || []) {
      annotated.append(el("li", {class: "note", "aria-label": "problem"},
        el("code", {class: "pointer"}, p.pointer || "(document)"), " ", p.reason));
    }
  });
  outcome.append(
    el("div", {class: "problems", id: "problems"},
      el("h2", {}, `${count} problem${count === 1 ? "" : "s"}; nothing was queued`),
      el("ul", {}, items)),
    annotated);
}
