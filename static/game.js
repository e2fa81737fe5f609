// The game's bootstrap: loads the WebAssembly client and hands it #game.
// Everything else (the canvas, the buttons, the log) lives in Rust
// (client-wasm); this file only starts it and exposes a read-only view of
// its state as `window.sophie` for tests and debugging.

// Imported when the page runs, not linked with this module: a server built
// without the client (no static/pkg) then gets a sentence, not a blank game.
// Under the study's path prefix behind a reverse proxy: `data-base` of #game.
const BASE = document.getElementById("game")?.dataset.base ?? "";
const CLIENT = `${BASE}/static/pkg/sophie_client.js`;
const CLIENT_WASM = `${BASE}/static/pkg/sophie_client_bg.wasm`;

// The game's words (`data-strings` of #game, message id -> text); a
// missing id shows as itself, as in the game.
function strings(root) {
  try {
    const parsed = JSON.parse(root?.dataset.strings ?? "{}");
    return parsed && typeof parsed === "object" ? parsed : {};
  } catch (_) {
    return {};
  }
}
const say = (root, id) => strings(root)[id] ?? id;

function addStylesheet() {
  const href = `${BASE}/static/game.css`;
  if (!document.querySelector(`link[href="${href}"]`)) {
    const link = document.createElement("link");
    link.rel = "stylesheet";
    link.href = href;
    document.head.append(link);
  }
}

// Whether the server has no game to give (a 404 for the client's files).
async function clientMissing() {
  const missing = await Promise.all(
    [CLIENT, CLIENT_WASM].map((url) =>
      fetch(url, { method: "HEAD" }).then((r) => r.status === 404, () => false),
    ),
  );
  return missing.includes(true);
}

async function showProblem(root, error) {
  console.error("sophie: the game could not start", error);
  const p = document.createElement("p");
  p.id = "game-problem";
  p.setAttribute("role", "alert");
  p.textContent = say(root, (await clientMissing()) ? "game-missing" : "game-failed");
  root.append(p);
}

// What the game needs of the browser. A platform's participant whose
// browser lacks it is offered the way back (`data-unsupported`: the
// platform's code for it), since reloading cannot help.
function browserCanPlay() {
  let canvas2d = false;
  try {
    canvas2d = !!document.createElement("canvas").getContext("2d");
  } catch (_) {
    canvas2d = false;
  }
  return typeof WebAssembly === "object" && typeof WebAssembly.instantiate === "function" && canvas2d;
}

function showUnsupported(root) {
  const p = document.createElement("p");
  p.id = "game-problem";
  p.setAttribute("role", "alert");
  p.textContent = say(root, "game-unsupported") + " ";
  if (root.dataset.unsupported) {
    const back = document.createElement("a");
    back.href = root.dataset.unsupported;
    back.textContent = root.dataset.unsupportedLabel || "Go back";
    p.append(back);
  }
  root.append(p);
}

const root = document.getElementById("game");
if (root && !browserCanPlay()) {
  showUnsupported(root);
} else if (root) {
  addStylesheet();
  try {
    const { default: init, start } = await import(CLIENT);
    await init();
    const client = start(root);
    window.sophie = Object.freeze({
      get state() {
        return JSON.parse(client.debug_json());
      },
    });
  } catch (error) {
    await showProblem(root, error);
  }
}
