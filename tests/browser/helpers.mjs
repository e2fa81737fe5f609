// Shared helpers of the browser tests: the browser, a participant's way in,
// the canvas's coordinates, the game's state, and the server's stored log.
//
// `cargo xtask test` starts the real server and passes SOPHIE_BASE_URL and
// SOPHIE_ADMIN_TOKEN. Nothing here sleeps to synchronise: every wait polls a
// condition of the page or the server, with a generous upper bound.
import { mkdirSync } from "node:fs";
import { join } from "node:path";
import { after, afterEach, before } from "node:test";
import { chromium } from "playwright-core";

export const BASE_URL = process.env.SOPHIE_BASE_URL;
export const ADMIN_TOKEN = process.env.SOPHIE_ADMIN_TOKEN;
if (!BASE_URL || !ADMIN_TOKEN) {
  throw new Error("SOPHIE_BASE_URL and SOPHIE_ADMIN_TOKEN must be set (run `cargo xtask test`)");
}

export const ARTIFACTS = new URL("./artifacts/", import.meta.url).pathname;
mkdirSync(ARTIFACTS, { recursive: true });

export const ALL_CONDITIONS = ["baseline", "guidance", "gaze-guide", "undo"];

export function launch() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      // The recruitment platforms' sites resolve nowhere: a participant sent
      // back to one is caught by the tests (`waitForRequest`), never sent.
      `--host-resolver-rules=${PLATFORM_HOSTS.map((host) => `MAP ${host} ~NOTFOUND`).join(", ")}`,
    ],
  });
}

/// The platforms' hosts that the browser tests' Chromium never reaches.
export const PLATFORM_HOSTS = ["app.prolific.com", "www.mturk.com", "workersandbox.mturk.com"];

/// Console messages that are not a fault of the page: a request that failed
/// or was answered with an error status, which the tests provoke on purpose
/// (network cuts, 409s). A Content-Security-Policy violation is never one.
function expectedConsoleError(text) {
  return text.startsWith("Failed to load resource") && !/Content Security Policy/i.test(text);
}

/// Makes every page of `context` report its errors into `problems`: page
/// errors, console errors, and Content-Security-Policy violations (also
/// reported from the page itself, whatever the console shows).
function watchContext(context, problems) {
  context.on("weberror", (error) => problems.push(`pageerror: ${error.error().message}`));
  context.on("console", (message) => {
    if (message.type() === "error" && !expectedConsoleError(message.text())) {
      problems.push(`console: ${message.text()}`);
    }
  });
  return context.addInitScript(() => {
    document.addEventListener("securitypolicyviolation", (event) => {
      console.error(`Content Security Policy violation: ${event.violatedDirective} blocked ${event.blockedURI || "inline code"}`);
    });
  });
}

/// One browser for the tests of a file: launched before the first, closed
/// after the last. Returns a function that gives it. Every context made
/// from it is watched, and a test fails if any of its pages had an error
/// in the console (a CSP violation, an uncaught exception, a failed start).
export function browserForTests() {
  let browser;
  const problems = [];
  before(async () => {
    browser = await launch();
    const newContext = browser.newContext.bind(browser);
    browser.newContext = async (...args) => {
      const context = await newContext(...args);
      await watchContext(context, problems);
      return context;
    };
  });
  afterEach(() => {
    const found = problems.splice(0);
    if (found.length) throw new Error(`errors in the browser console:\n${found.join("\n")}`);
  });
  after(async () => {
    await browser?.close();
  });
  return () => browser;
}

/// Polls `check` (async, returns a truthy value when done) until it holds.
export async function waitFor(check, what, timeoutMs = 30_000, everyMs = 50) {
  const deadline = Date.now() + timeoutMs;
  let last;
  for (;;) {
    try {
      last = await check();
    } catch (error) {
      last = error;
      if (Date.now() > deadline) throw error;
    }
    if (last && !(last instanceof Error)) return last;
    if (Date.now() > deadline) {
      throw new Error(`timed out waiting for ${what} (last: ${last instanceof Error ? last.message : JSON.stringify(last)})`);
    }
    await new Promise((resolve) => setTimeout(resolve, everyMs));
  }
}

/// A fresh participant: a new browser context (its own cookies and
/// storage) that goes intro -> consent -> play and waits for the game.
export async function participant(browser) {
  const context = await browser.newContext({ viewport: { width: 1000, height: 1200 } });
  const page = await context.newPage();
  const problems = [];
  page.on("pageerror", (error) => problems.push(`pageerror: ${error.message}`));
  page.on("console", (message) => {
    if (message.type() === "error") problems.push(`console: ${message.text()}`);
  });
  await page.goto(BASE_URL + "/");
  await page.getByRole("link", { name: "Begin" }).click();
  await page.waitForURL("**/consent");
  await page.getByRole("button", { name: "I agree" }).click();
  await page.waitForURL("**/play");
  await waitForGame(page);
  const game = page.locator("#game");
  const info = {
    sessionId: await game.getAttribute("data-session-id"),
    condition: await game.getAttribute("data-condition"),
    variant: await game.getAttribute("data-variant"),
    config: JSON.parse(await game.getAttribute("data-config")),
  };
  return { context, page, problems, ...info };
}

/// Fresh participants until one is in one of `wanted` conditions; the
/// others are closed. Assignment is balanced, so a few tries suffice.
export async function participantIn(browser, wanted, tries = 12) {
  for (let i = 0; i < tries; i++) {
    const p = await participant(browser);
    if (wanted.includes(p.condition)) return p;
    await p.context.close();
  }
  throw new Error(`no session in ${wanted.join(" or ")} after ${tries} consents`);
}

export async function waitForGame(page) {
  await page.waitForFunction(() => window.sophieReady === true, null, { timeout: 30_000 });
}

export async function state(page) {
  return page.evaluate(() => window.sophie.state);
}

/// Waits until the game's state satisfies `predicate`, and returns it.
export async function waitForState(page, predicate, what, timeoutMs = 30_000) {
  return waitFor(async () => {
    const s = await state(page);
    return predicate(s) ? s : false;
  }, what, timeoutMs);
}

/// Presses Start and waits for Sophie's first action.
export async function startTraining(page) {
  await page.locator("#start-button").click();
  return waitForState(page, (s) => s.stage === "training" && s.step >= 1, "training", 60_000);
}

/// Page coordinates of a point of the 800x600 canvas, and the scale.
export async function canvasPoint(page, x, y) {
  // The mouse reaches only what is in the viewport.
  await page.locator("#scene").scrollIntoViewIfNeeded();
  const box = await page.locator("#scene").boundingBox();
  const scale = box.width / 800;
  return { x: box.x + x * scale, y: box.y + y * scale, scale };
}

/// A real mouse drag on the canvas: `dy` logical pixels (negative is up).
export async function drag(page, x, y, dy) {
  const from = await canvasPoint(page, x, y);
  await page.mouse.move(from.x, from.y);
  await page.mouse.down();
  await page.mouse.move(from.x, from.y + (dy * from.scale) / 2, { steps: 4 });
  await page.mouse.move(from.x, from.y + dy * from.scale, { steps: 4 });
  await page.mouse.up();
}

export function objectCentre(s, name) {
  const o = s.objects.find((o) => o.name === name);
  if (!o) throw new Error(`no object ${name} in ${JSON.stringify(s.objects)}`);
  return { x: o.x + o.w / 2, y: o.y + o.h / 2 };
}

export async function rightClick(page, x, y) {
  const p = await canvasPoint(page, x, y);
  await page.mouse.click(p.x, p.y, { button: "right" });
}

/// Counts pixels of the canvas close to a colour (in the page, from the
/// canvas's own bitmap).
export async function countPixels(page, [r, g, b], tolerance = 14) {
  return page.evaluate(
    ([r, g, b, tolerance]) => {
      const canvas = document.getElementById("scene");
      const ctx = canvas.getContext("2d");
      const data = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
      let n = 0;
      for (let i = 0; i < data.length; i += 4) {
        if (Math.abs(data[i] - r) <= tolerance && Math.abs(data[i + 1] - g) <= tolerance && Math.abs(data[i + 2] - b) <= tolerance) n++;
      }
      return n;
    },
    [r, g, b, tolerance],
  );
}

/// How many distinct colours the canvas shows (a blank canvas has one).
export async function distinctColours(page) {
  return page.evaluate(() => {
    const canvas = document.getElementById("scene");
    const data = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data;
    const seen = new Set();
    for (let i = 0; i < data.length; i += 16) seen.add((data[i] << 16) | (data[i + 1] << 8) | data[i + 2]);
    return seen.size;
  });
}

export async function screenshot(page, name) {
  const path = join(ARTIFACTS, name);
  await page.locator("#scene").screenshot({ path });
  return path;
}

/// The session as the server has it, asked with the participant's cookie.
export async function sessionLog(page, sessionId) {
  return page.evaluate(async (id) => {
    const response = await fetch(`/api/sessions/${id}`, { cache: "no-store" });
    return { status: response.status, body: await response.json() };
  }, sessionId);
}

/// The unacknowledged events this browser keeps for the session, if any.
export async function storedOutbox(page, sessionId) {
  return page.evaluate((id) => localStorage.getItem(`sophie-outbox-${id}`), sessionId);
}

/// The admin export of every event, parsed into objects (one per row).
export async function exportedEvents() {
  const response = await fetch(BASE_URL + "/admin/export/events.csv", {
    headers: { Authorization: `Bearer ${ADMIN_TOKEN}` },
  });
  if (response.status !== 200) throw new Error(`events.csv: ${response.status}`);
  const rows = parseCsv(await response.text());
  const header = rows.shift();
  return rows.filter((r) => r.length === header.length).map((r) => Object.fromEntries(header.map((h, i) => [h, r[i]])));
}

/// RFC 4180 CSV: quoted fields may hold commas, quotes and newlines.
export function parseCsv(text) {
  const rows = [];
  let row = [];
  let field = "";
  let quoted = false;
  for (let i = 0; i < text.length; i++) {
    const c = text[i];
    if (quoted) {
      if (c === '"' && text[i + 1] === '"') {
        field += '"';
        i++;
      } else if (c === '"') {
        quoted = false;
      } else {
        field += c;
      }
    } else if (c === '"') {
      quoted = true;
    } else if (c === ",") {
      row.push(field);
      field = "";
    } else if (c === "\n" || c === "\r") {
      if (c === "\r" && text[i + 1] === "\n") i++;
      row.push(field);
      rows.push(row);
      row = [];
      field = "";
    } else {
      field += c;
    }
  }
  if (field !== "" || row.length) {
    row.push(field);
    rows.push(row);
  }
  return rows;
}

/// The log checks of the issue: steps contiguous (each event's step is the
/// number of actions before it), time never back, one start, and the log
/// ends with its test when `finished`.
export function checkLog(assert, events, { finished }) {
  let actions = 0;
  let lastT = 0;
  for (const [i, e] of events.entries()) {
    assert.equal(e.step, actions, `event ${i} (${e.type}) has step ${e.step}, expected ${actions}`);
    assert.ok(e.t_ms >= lastT, `event ${i} goes back in time`);
    lastT = e.t_ms;
    if (e.type === "action") actions++;
  }
  assert.equal(events.filter((e) => e.type === "start").length, 1, "one start");
  if (finished) {
    assert.equal(events.filter((e) => e.type === "ready").length, 1, "one ready");
    assert.equal(events.filter((e) => e.type === "test_end").length, 1, "one test_end");
    assert.equal(events.at(-1).type, "test_end", "the log ends with the test");
  }
}
