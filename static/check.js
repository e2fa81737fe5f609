// The introduction's check that this browser can run the game (WebAssembly
// and a 2D canvas). If it cannot, "Begin" gives way to a sentence that says
// so (and, on a platform, a link back to it with the platform's code), so
// that nobody consents to a game that cannot start.
(function () {
  const begin = document.getElementById("begin");
  const unsupported = document.getElementById("unsupported");
  if (!begin || !unsupported) return;
  let canvas2d = false;
  try {
    canvas2d = !!document.createElement("canvas").getContext("2d");
  } catch (_) {
    canvas2d = false;
  }
  const wasm = typeof WebAssembly === "object" && typeof WebAssembly.instantiate === "function";
  if (!wasm || !canvas2d) {
    begin.hidden = true;
    unsupported.hidden = false;
  }
})();
