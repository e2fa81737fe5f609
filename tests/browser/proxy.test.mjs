// The study behind a real reverse proxy: Caddy running the researcher's
// own deploy/Caddyfile, the study under the path prefix /kitchen. One
// participant's whole flow goes through it, and every URL the browser asks
// for is under the prefix: the pages, the static files, the WebAssembly and
// the game's API calls.
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { mkdtempSync, openSync, rmSync } from "node:fs";
import { createServer } from "node:net";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { after, test } from "node:test";

import {
  ARTIFACTS,
  browserForTests,
  drag,
  parseCsv,
  startTraining,
  state,
  waitFor,
  waitForGame,
  waitForState,
} from "./helpers.mjs";
import { startServer } from "./servers.mjs";

const CADDYFILE = new URL("../../deploy/Caddyfile", import.meta.url).pathname;
const PREFIX = "/kitchen";

const browser = browserForTests();

/// A loopback port that was free a moment ago (Caddy listens on it).
function freePort() {
  return new Promise((resolve, reject) => {
    const probe = createServer();
    probe.once("error", reject);
    probe.listen(0, "127.0.0.1", () => {
      const { port } = probe.address();
      probe.close(() => resolve(port));
    });
  });
}

let caddy;
let caddyHome;

/// `caddy run` with deploy/Caddyfile: an http site on `site`, the study at
/// `upstream` under the prefix, no admin endpoint, its state in a
/// temporary folder. Stopped when the file's tests end.
function startCaddy(site, upstream) {
  const home = mkdtempSync(join(tmpdir(), "sophie-caddy-"));
  caddyHome = home;
  const log = openSync(join(ARTIFACTS, "caddy.log"), "w");
  caddy = spawn("caddy", ["run", "--config", CADDYFILE, "--adapter", "caddyfile"], {
    env: {
      ...process.env,
      SOPHIE_SITE: site,
      SOPHIE_PREFIX: PREFIX,
      SOPHIE_UPSTREAM: upstream,
      SOPHIE_CADDY_ADMIN: "off",
      HOME: home,
      XDG_DATA_HOME: join(home, "data"),
      XDG_CONFIG_HOME: join(home, "config"),
    },
    stdio: ["ignore", log, log],
  });
  return caddy;
}

after(async () => {
  if (caddy && caddy.exitCode === null && caddy.signalCode === null) {
    const exited = new Promise((resolve) => caddy.once("exit", resolve));
    caddy.kill("SIGTERM");
    await exited;
  }
  if (caddyHome) rmSync(caddyHome, { recursive: true, force: true });
});

// Started at the top of the file, not in a `before` hook, so that their
// `after` belongs to the whole file (one in a hook runs after the first test).
const site = `http://127.0.0.1:${await freePort()}`;
const server = await startServer({
  name: "proxy-server",
  args: ["--public-url", `${site}${PREFIX}`, "--trusted-proxy", "127.0.0.1"],
});
startCaddy(site, new URL(server.url).host);
let caddyExited = null;
caddy.once("exit", (code) => (caddyExited = code));
await waitFor(
  async () => {
    if (caddyExited !== null) throw new Error(`caddy exited with ${caddyExited} (see artifacts/caddy.log)`);
    const response = await fetch(`${site}${PREFIX}/api/study`).catch(() => null);
    return response?.status === 200;
  },
  "the study through Caddy",
  30_000,
);

/// The admin export of every event, fetched through the proxy.
async function exportedEvents() {
  const response = await fetch(`${site}${PREFIX}/admin/export/events.csv`, {
    headers: { Authorization: `Bearer ${server.token}` },
  });
  assert.equal(response.status, 200, "events.csv through the proxy");
  const rows = parseCsv(await response.text());
  const header = rows.shift();
  return rows.filter((r) => r.length === header.length).map((r) => Object.fromEntries(header.map((h, i) => [h, r[i]])));
}

test("the bare site address leads to the study, and other paths are not the study's", async () => {
  const bare = await fetch(`${site}/`, { redirect: "manual" });
  assert.equal(bare.status, 302);
  assert.equal(bare.headers.get("location"), `${PREFIX}/`);
  assert.equal((await fetch(`${site}/play`, { redirect: "manual" })).status, 404);
  assert.equal((await fetch(`${site}${PREFIX}ette`, { redirect: "manual" })).status, 404);
});

test("a participant's whole flow goes through the proxy under its prefix", async () => {
  const context = await browser().newContext({ viewport: { width: 1000, height: 1200 } });
  const visited = [];
  context.on("request", (request) => {
    if (!request.url().startsWith("data:")) visited.push(request.url());
  });
  const page = await context.newPage();

  await page.goto(`${site}${PREFIX}/`);
  await page.getByRole("link", { name: "Begin" }).click();
  await page.waitForURL(`${site}${PREFIX}/consent`);
  await page.getByRole("button", { name: "I agree" }).click();
  await page.waitForURL(`${site}${PREFIX}/play`);
  await waitForGame(page);
  const sessionId = await page.locator("#game").getAttribute("data-session-id");
  assert.equal(await page.locator("#game").getAttribute("data-base"), PREFIX);

  // Train a little: one reward by a real drag, then "Sophie is Ready!".
  await startTraining(page);
  await drag(page, 400, 440, -60);
  await waitForState(page, (s) => s.rewards.some((r) => !r.practice), "a reward");
  await page.locator("#ready-button").click();
  await waitForState(page, (s) => s.stage === "finished", "the end of the test", 180_000);
  await page.locator("#to-survey").waitFor({ state: "visible", timeout: 30_000 });
  assert.equal((await state(page)).all_acknowledged, true);
  assert.equal(await page.locator("#to-survey").getAttribute("href"), `${PREFIX}/survey`);

  // The events arrived: the server stored them from the client the proxy named.
  const events = (await exportedEvents()).filter((r) => r.session_id === sessionId);
  assert.ok(events.some((e) => e.type === "reward"), "the reward is stored");
  assert.equal(events.filter((e) => e.type === "test_end").length, 1, "the test is stored");

  // The questionnaire, then the raffle (or the thanks).
  await page.locator("#to-survey").click();
  await page.waitForURL(`${site}${PREFIX}/survey`);
  const names = await page
    .locator("fieldset.item input[type=radio]")
    .evaluateAll((inputs) => [...new Set(inputs.map((i) => i.name))]);
  assert.equal(names.length, 18);
  for (const [i, name] of names.entries()) {
    await page.locator(`input[name="${name}"][value="${(i % 7) + 1}"]`).check();
  }
  await page.getByRole("button", { name: "Send my answers" }).click();
  await page.waitForURL(new RegExp(`^${site}${PREFIX}/(raffle|thanks)$`));
  if (page.url().endsWith("/raffle")) {
    await page.locator("#email").fill(`sophie-${sessionId.slice(0, 8)}@example.org`);
    await page.getByRole("button", { name: "Enter the raffle" }).click();
    await page.waitForURL(`${site}${PREFIX}/thanks`);
  }

  // Every request went to the proxy, under the prefix: none to the server itself.
  assert.ok(visited.some((url) => url.endsWith("/sophie_client_bg.wasm")), "the wasm was loaded");
  assert.ok(visited.some((url) => url.includes(`/api/sessions/${sessionId}/events`)), "the game's API calls");
  const outside = visited.filter((url) => !url.startsWith(`${site}${PREFIX}/`));
  assert.deepEqual(outside, [], "every URL under the prefix");
  await context.close();
});
