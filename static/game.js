// The game's bootstrap: loads the WebAssembly client and hands it #game.
// Everything else (the canvas, the buttons, the log) lives in Rust
// (client-wasm); this file only starts it and exposes a read-only view of
// its state as `window.sophie` for tests and debugging.
import init, { start } from "/static/pkg/sophie_client.js";

function addStylesheet() {
  const href = "/static/game.css";
  if (!document.querySelector(`link[href="${href}"]`)) {
    const link = document.createElement("link");
    link.rel = "stylesheet";
    link.href = href;
    document.head.append(link);
  }
}

function showProblem(root, error) {
  console.error("sophie: the game could not start", error);
  const p = document.createElement("p");
  p.id = "game-problem";
  p.setAttribute("role", "alert");
  p.textContent =
    "Sorry, the game could not start in this browser. Please reload the page, " +
    "or try a current version of Firefox, Chrome, Edge or Safari.";
  root.append(p);
}

const root = document.getElementById("game");
if (root) {
  addStylesheet();
  try {
    await init();
    const client = start(root);
    window.sophie = Object.freeze({
      get state() {
        return JSON.parse(client.debug_json());
      },
    });
  } catch (error) {
    showProblem(root, error);
  }
}
