// Size and speed figures for BENCHMARKS.md (run by `cargo xtask measure`,
// which starts the server): the first frame after navigation, and a
// frame's update and draw time in the browser. Not a test: it only prints.
import { gzipSync } from "node:zlib";
import { readFileSync } from "node:fs";

import { drag, launch, participant, startTraining, state, waitForGame, waitForState } from "./helpers.mjs";

const browser = await launch();
const { page, context } = await participant(browser);

// The first frame: performance.now() (ms since navigation start) when the
// first frame has been painted, over several loads of /play.
const firsts = [];
for (let i = 0; i < 7; i++) {
  await page.reload();
  await waitForGame(page);
  firsts.push(await page.evaluate(() => window.sophieFirstFrameMs));
}
firsts.sort((a, b) => a - b);

// Frames while Sophie trains and messages are dragged.
await startTraining(page);
for (let i = 0; i < 10; i++) {
  await drag(page, 380 + i * 5, 440, i % 2 ? 60 : -60);
}
await waitForState(page, (s) => s.step >= 6, "six actions", 120_000);
const s = await state(page);
const wasm = readFileSync(new URL("../../static/pkg/sophie_client_bg.wasm", import.meta.url));
console.log(`wasm: ${(wasm.length / 1024).toFixed(1)} KB, ${(gzipSync(wasm, { level: 9 }).length / 1024).toFixed(1)} KB gzipped (node zlib, level 9)`);
console.log(`first frame after navigation: median ${firsts[3].toFixed(0)} ms (min ${firsts[0].toFixed(0)}, max ${firsts.at(-1).toFixed(0)}) over ${firsts.length} loads`);
console.log(`frame (input + updates + draw + DOM): mean ${s.perf.mean_frame_ms.toFixed(3)} ms, max ${s.perf.max_frame_ms.toFixed(2)} ms over ${s.perf.frames} frames`);
await context.close();
await browser.close();
