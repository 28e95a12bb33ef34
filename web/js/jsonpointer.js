// Where a JSON pointer (RFC 6901) points in the text the user typed: the line of each member's
// key and each element's value, so the API's problems can be shown beside the offending line.

function escapeToken(key) {
  return key.replace(/~/g, "~0").replace(/\//g, "~1");
}

/** Map pointer -> 1-based line, for as much of `text` as parses. */
export function pointerLines(text) {
  const lines = new Map();
  let i = 0;
  let line = 1;
  const fail = () => { throw new SyntaxError(`line ${line}`); };
  const ws = () => {
    while (i < text.length) {
      const c = text[i];
      if (c === "\n") { line += 1; i += 1; } else if (c === " " || c === "\t" || c === "\r") i += 1;
      else break;
    }
  };
  const string = () => {
    let out = "";
    i += 1;
    while (i < text.length && text[i] !== '"') {
      if (text[i] === "\\") {
        const n = text[i + 1];
        if (n === "u") {
          out += String.fromCharCode(parseInt(text.substr(i + 2, 4), 16));
          i += 6;
          continue;
        }
        out += {n: "\n", t: "\t", r: "\r", b: "\b", f: "\f"}[n] ?? n;
        i += 2;
        continue;
      }
      if (text[i] === "\n") line += 1;
      out += text[i];
      i += 1;
    }
    if (i >= text.length) fail();
    i += 1;
    return out;
  };
  const value = (pointer, atLine) => {
    ws();
    lines.set(pointer, atLine ?? line);
    const c = text[i];
    if (c === "{") {
      i += 1;
      ws();
      if (text[i] === "}") { i += 1; return; }
      for (;;) {
        ws();
        if (text[i] !== '"') fail();
        const keyLine = line;
        const key = string();
        ws();
        if (text[i] !== ":") fail();
        i += 1;
        value(`${pointer}/${escapeToken(key)}`, keyLine);
        ws();
        if (text[i] === ",") { i += 1; continue; }
        if (text[i] === "}") { i += 1; return; }
        fail();
      }
    }
    if (c === "[") {
      i += 1;
      ws();
      if (text[i] === "]") { i += 1; return; }
      for (let n = 0; ; n += 1) {
        value(`${pointer}/${n}`);
        ws();
        if (text[i] === ",") { i += 1; continue; }
        if (text[i] === "]") { i += 1; return; }
        fail();
      }
    }
    if (c === '"') { string(); return; }
    const m = /^(-?\d+(\.\d+)?([eE][+-]?\d+)?|true|false|null)/.exec(text.slice(i, i + 400));
    if (!m) fail();
    i += m[0].length;
  };
  try {
    value("");
  } catch {
    // What parsed so far still places the problems the server found.
  }
  return lines;
}

/** The line of `pointer`, or of its nearest ancestor that is in the text (a missing member). */
export function lineOf(lines, pointer) {
  let p = pointer || "";
  for (;;) {
    if (lines.has(p)) return lines.get(p);
    if (p === "") return 1;
    p = p.slice(0, p.lastIndexOf("/"));
  }
}
