// Element building without HTML strings: every text goes in as a text node, so job names, scene
// text and server messages can never become markup.

/** el("td", {class: "x"}, "text", childNode) */
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === null || v === undefined || v === false) continue;
    if (k === "class") e.className = v;
    else if (k.startsWith("on") && typeof v === "function") e.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(e.dataset, v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return e;
}

export function formatTime(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? String(iso) : d.toLocaleString();
}

export function formatDuration(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return "—";
  const s = Math.max(0, Math.round(seconds));
  if (s < 60) return `${s} s`;
  const m = Math.floor(s / 60);
  if (m < 60) return `${m} min ${s % 60} s`;
  return `${Math.floor(m / 60)} h ${m % 60} min`;
}

export function statusBadge(status) {
  return el("span", {class: `status status-${status}`, dataset: {status}}, status);
}

/** A progress bar whose value the tests read (value 0..1). */
export function progressBar() {
  const bar = el("progress", {max: "1", value: "0"});
  const label = el("span", {class: "pct"}, "0%");
  const box = el("span", {class: "progress"}, bar, label);
  box.set = (fraction) => {
    const f = Math.min(1, Math.max(0, Number(fraction) || 0));
    bar.value = f;
    label.textContent = `${Math.round(f * 100)}%`;
  };
  return box;
}

export function setNotice(text, isError = false) {
  const n = document.getElementById("notice");
  n.textContent = text || "";
  n.classList.toggle("error", Boolean(isError));
}
