// The dashboard's router: #/ (queue), #/submit, #/jobs/ID. Each page gets an AbortSignal that
// fires when the user leaves it, which ends its event streams, timers and WebGL context.
import {queuePage} from "./queue.js";
import {submitPage} from "./submit.js";
import {jobPage} from "./job.js";
import {el, setNotice} from "./dom.js";

const routes = [
  [/^#?\/?$/, "queue", queuePage],
  [/^#\/submit$/, "submit", submitPage],
  [/^#\/jobs\/([0-9a-f]{32})$/, "job", jobPage],
];

let leave = null;

function route() {
  if (leave) leave.abort();
  leave = new AbortController();
  const main = document.getElementById("main");
  main.replaceChildren();
  setNotice("");
  const hash = window.location.hash || "#/";
  for (const [pattern, name, page] of routes) {
    const m = pattern.exec(hash);
    if (!m) continue;
    document.body.dataset.page = name;
    for (const a of document.querySelectorAll("nav a"))
      a.classList.toggle("active", a.dataset.nav === name);
    page(main, {signal: leave.signal, params: m.slice(1)}).catch((e) => {
      if (!leave.signal.aborted) setNotice(e.message, true);
    });
    return;
  }
  document.body.dataset.page = "none";
  main.append(el("p", {class: "error"}, "No such page: ", hash), el("a", {href: "#/"}, "to the queue"));
}

window.addEventListener("hashchange", route);
route();
