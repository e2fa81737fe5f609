// The documentation's screenshots, taken from the real product so that they
// stay true: a Prolific study from the introduction (with Prolific's ids)
// to the redirect back to Prolific, the game in each of the four
// conditions, a researcher watching one of them live, and the
// researcher's pages, a stored session replayed among them. They are written to
// docs/screenshots/; the last test checks that every screenshot a document
// cites (`screenshots/NAME.png` in docs/*.md) was written by this run.
//
// Nothing leaves the machine: Prolific's completion page is answered here.
import assert from "node:assert/strict";
import { spawn, execFileSync } from "node:child_process";
import { mkdirSync, mkdtempSync, readdirSync, readFileSync, rmSync, statSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { after, test } from "node:test";

import {
  browserForTests,
  canvasPoint,
  drag,
  objectCentre,
  parseCsv,
  rightClick,
  startTraining,
  state,
  waitFor,
  waitForGame,
  waitForState,
} from "./helpers.mjs";
import { SERVER_BIN, startServer } from "./servers.mjs";

const browser = browserForTests();

const DOCS = new URL("../../docs/", import.meta.url).pathname;
const SHOTS = join(DOCS, "screenshots");
mkdirSync(SHOTS, { recursive: true });
const VIEWPORT = { width: 1000, height: 900 };
const COMPLETED = "C1A2B3C4";
const PUBLIC_URL = "https://study.example.org/kitchen";
const written = new Map();

/// A Prolific study whose four first participants get the four conditions
/// (balanced assignment, a fixed seed), paid by Prolific (no raffle).
const STUDY = `
title = "Sophie's Kitchen"
assignment_seed = 7
target = 40

[raffle]
enabled = false

[recruitment]
platform = "prolific"

[recruitment.codes]
completed = "${COMPLETED}"
no_consent = "NOCONSENT"
withdrew = "WITHDREW"
already_took_part = "REPEAT"
unsupported_browser = "NOBROWSER"
`;

async function shoot(target, name, options = {}) {
  const path = join(SHOTS, name);
  await target.screenshot({ path, ...options });
  assert.ok(statSync(path).size > 2_000, `${name} has content`);
  written.set(name, statSync(path).mtimeMs);
}

/// Prolific's ids as Prolific fills them in: 24 hexadecimal digits each.
function prolificIds(i) {
  const hex = (n) => n.toString(16).padStart(24, "0");
  return `PROLIFIC_PID=${hex(0x5f1e2d3c + i)}&STUDY_ID=${hex(0x60aabbcc)}&SESSION_ID=${hex(0x61aa0000 + i)}`;
}

/// A Prolific participant through the introduction and the consent form to
/// the game; the first one's pages are photographed on the way.
async function arrive(url, i) {
  const context = await browser().newContext({ viewport: VIEWPORT });
  await context.route("https://app.prolific.com/**", (route) =>
    route.fulfill({ status: 200, contentType: "text/html", body: "<!doctype html><title>Prolific</title><p>Back on Prolific." }),
  );
  const page = await context.newPage();
  await page.goto(`${url}/?${prolificIds(i)}`);
  if (i === 0) await shoot(page, "intro.png");
  await page.getByRole("link", { name: "Begin" }).click();
  await page.waitForURL(/\/consent\?PROLIFIC_PID=/);
  if (i === 0) await shoot(page, "consent.png");
  await page.getByRole("button", { name: "I agree" }).click();
  await page.waitForURL("**/play");
  await waitForGame(page);
  const condition = await page.locator("#game").getAttribute("data-condition");
  return { context, page, condition };
}

/// A few seconds of training with real feedback, then the scene: the gaze
/// in gaze-guide, a guidance square in guidance, a reward being given in
/// baseline and a punishment in undo. Taken again if Sophie moved on
/// while the picture was taken.
async function trainAndShoot({ page, condition }) {
  await startTraining(page);
  for (let rewards = 1; rewards <= 2; rewards++) {
    await waitForState(page, (s) => s.phase === "wait" && s.step >= rewards, `${condition}: Sophie waiting`, 60_000);
    await drag(page, 400, 440, rewards === 1 ? -70 : 50);
    await waitForState(page, (s) => s.rewards.filter((r) => !r.practice).length >= rewards, `${condition}: reward ${rewards}`);
  }
  for (let attempt = 0; attempt < 10; attempt++) {
    if (await sceneShot(page, condition)) return;
  }
  throw new Error(`${condition}: no steady moment for the screenshot`);
}

async function sceneShot(page, condition) {
  const name = `game-${condition}.png`;
  const game = page.locator("#game");
  const gazing = async () => /Sophie looks at the/.test(await page.locator("#scene-text").textContent());
  if (condition === "gaze-guide") {
    await waitFor(gazing, "a gaze", 60_000, 20);
    const { step } = await state(page);
    await shoot(game, name);
    return (await gazing()) && (await state(page)).step === step;
  }
  // The guidance learner waits for guidance after the reward window.
  const left = condition === "guidance" ? 1000 : 600;
  const s = await waitForState(page, (s) => s.phase === "wait" && s.phase_left_ms > left, `${condition}: a wait`, 60_000);
  if (condition === "guidance") {
    const tray = objectCentre(s, "tray");
    await rightClick(page, tray.x, tray.y);
    await waitForState(page, (s) => s.marks >= 1, "the guidance square");
    await shoot(game, name);
    const after = await state(page);
    return after.step === s.step && after.phase === "wait";
  }
  // A drag held while the picture is taken: up (a reward) or down.
  const from = await canvasPoint(page, 400, 440);
  const dy = (condition === "undo" ? 70 : -70) * from.scale;
  await page.mouse.move(from.x, from.y);
  await page.mouse.down();
  await page.mouse.move(from.x, from.y + dy, { steps: 6 });
  await waitForState(page, (s) => s.dragging, "the drag");
  await shoot(game, name);
  await page.mouse.up();
  return true;
}

/// "Sophie is Ready!" in every participant's game: the first whose test
/// ends is the one that goes on; the others stop waiting.
async function firstToFinish(participants) {
  let finished = false;
  const one = async (p) => {
    await p.page.locator("#ready-button").click();
    const deadline = Date.now() + 150_000;
    while (!finished) {
      if ((await state(p.page)).stage === "finished") {
        finished = true;
        return p;
      }
      if (Date.now() > deadline) throw new Error(`${p.condition}: the test did not end`);
      await new Promise((resolve) => setTimeout(resolve, 100));
    }
    throw new Error(`${p.condition}: another test ended first`);
  };
  return Promise.any(participants.map(one));
}

/// The admin's pages of a study that simulated participants filled
/// (`sophie simulate --db`), served as the real study would be.
async function filledStudy() {
  const dir = mkdtempSync(join(tmpdir(), "sophie-shots-"));
  after(() => rmSync(dir, { recursive: true, force: true }));
  const db = join(dir, "study.db");
  execFileSync(SERVER_BIN, ["simulate", "--db", db, "--sessions", "24", "--teacher", "noisy", "--seed", "3"], {
    cwd: dir,
    stdio: ["ignore", "ignore", "inherit"],
    env: Object.fromEntries(Object.entries(process.env).filter(([name]) => !name.startsWith("SOPHIE_"))),
  });
  writeFileSync(join(dir, "study.toml"), STUDY);
  const token = "screenshots-admin-token";
  const child = spawn(SERVER_BIN, [
    "serve",
    "--addr",
    "127.0.0.1:0",
    "--db",
    db,
    "--study",
    join(dir, "study.toml"),
    "--admin-token",
    token,
    // As behind deploy/Caddyfile: the study URL on /admin is the public one.
    "--public-url",
    PUBLIC_URL,
  ], {
    cwd: dir,
    stdio: ["ignore", "pipe", "ignore"],
  });
  after(() => {
    if (child.exitCode === null) child.kill("SIGTERM");
  });
  const url = await new Promise((resolve, reject) => {
    let out = "";
    child.stdout.on("data", (chunk) => {
      out += chunk;
      const found = /listening on (http:\/\/\S+)/.exec(out);
      if (found) resolve(found[1]);
    });
    child.on("exit", (code) => reject(new Error(`the filled study's server exited with ${code}: ${out}`)));
  });
  child.stdout.resume();
  // The server takes its paths with the public URL's prefix too.
  return { url: url + new URL(PUBLIC_URL).pathname, token };
}

test("the participant's pages and the game in each condition, on Prolific", async () => {
  const { url, token } = await startServer({ name: "screenshots", study: STUDY });
  const participants = [];
  for (let i = 0; i < 4; i++) participants.push(await arrive(url, i));
  assert.deepEqual(
    participants.map((p) => p.condition).sort(),
    ["baseline", "gaze-guide", "guidance", "undo"],
    "balanced assignment gives the first four participants the four conditions",
  );
  await Promise.all(participants.map(trainAndShoot));

  // A researcher watching the gaze-guide participant live.
  const gazing = participants.find((p) => p.condition === "gaze-guide");
  const watched = await gazing.page.locator("#game").getAttribute("data-session-id");
  const researcher = await browser().newContext({ viewport: { width: 1400, height: 1000 } });
  await researcher.setExtraHTTPHeaders({ Authorization: `Bearer ${token}` });
  const viewer = await researcher.newPage();
  await viewer.goto(`${url}/admin/sessions/${watched}`);
  await viewer.waitForFunction(() => window.sophieViewerReady === true, null, { timeout: 30_000 });
  assert.equal(await viewer.evaluate(() => window.sophieViewer.state.live), true);
  await shoot(viewer.locator("#viewer-section"), "viewer-live.png");
  await researcher.close();

  // The first to finish the test shows the score, answers the survey and
  // goes back to Prolific with the completion code.
  const p = await firstToFinish(participants);
  await p.page.locator("#to-survey").waitFor({ state: "visible", timeout: 30_000 });
  await shoot(p.page.locator("#game"), "score.png");
  await p.page.locator("#to-survey").click();
  await p.page.waitForURL("**/survey");
  await shoot(p.page, "survey.png");
  const names = await p.page.locator("fieldset.item input[type=radio]").evaluateAll((inputs) => [...new Set(inputs.map((i) => i.name))]);
  assert.equal(names.length, 18);
  for (const [i, name] of names.entries()) {
    await p.page.locator(`input[name="${name}"][value="${(i % 7) + 1}"]`).check();
  }
  await p.page.getByRole("button", { name: "Send my answers" }).click();
  await p.page.waitForURL("https://app.prolific.com/**");
  assert.equal(new URL(p.page.url()).searchParams.get("cc"), COMPLETED, "back on Prolific with the completion code");
  for (const q of participants) await q.context.close();
});

test("the researcher's overview, the Prolific study URL and the analysis", async () => {
  const { url, token } = await filledStudy();
  const context = await browser().newContext({ viewport: VIEWPORT });
  await context.setExtraHTTPHeaders({ Authorization: `Bearer ${token}` });
  const page = await context.newPage();
  await page.goto(`${url}/admin`);
  await page.locator("#headline").waitFor();
  await shoot(page, "admin.png");
  const studyUrl = await page.locator("#study-url").inputValue();
  assert.equal(
    studyUrl,
    `${PUBLIC_URL}/?PROLIFIC_PID={{%PROLIFIC_PID%}}&STUDY_ID={{%STUDY_ID%}}&SESSION_ID={{%SESSION_ID%}}`,
  );
  await page.locator("#recruitment").scrollIntoViewIfNeeded();
  await shoot(page.locator("#recruitment"), "admin-recruitment.png");
  await page.goto(`${url}/admin/analysis`);
  await page.locator("h1").waitFor();
  await shoot(page, "analysis.png");
  // A simulated session replayed at a step, with the agent's mind.
  const list = await (await fetch(`${url}/admin/api/sessions?stage=surveyed`, { headers: { Authorization: `Bearer ${token}` } })).json();
  await page.setViewportSize({ width: 1400, height: 1000 });
  await page.goto(`${url}/admin/sessions/${list.sessions[0].session_id}?step=12`);
  await page.waitForFunction(() => window.sophieViewerReady === true, null, { timeout: 30_000 });
  assert.equal(await page.evaluate(() => window.sophieViewer.state.step), 12);
  await shoot(page.locator("#viewer-section"), "viewer-replay.png");
  await context.close();
});

const PHONE = { viewport: { width: 390, height: 844 }, hasTouch: true, isMobile: true, deviceScaleFactor: 2 };

/// A study offered in English and German: the introduction on an English
/// phone, then a German phone participant the whole way, from the
/// introduction to the thanks page, every page in German and the session
/// recorded as German.
test("a study in two languages on a phone: the introduction, and a German participant to the end", async () => {
  const server = await startServer({ name: "screenshots-phone", study: 'title = "Sophie\'s Kitchen"\nlanguages = ["en", "de"]\n' });
  const english = await browser().newContext({ ...PHONE, locale: "en-GB" });
  const intro = await english.newPage();
  await intro.goto(server.url + "/");
  await intro.getByRole("link", { name: "Begin" }).waitFor();
  await shoot(intro, "intro-phone.png");
  await english.close();

  const context = await browser().newContext({ ...PHONE, locale: "de-DE" });
  const page = await context.newPage();
  await page.goto(server.url + "/");
  assert.equal(await page.locator("html").getAttribute("lang"), "de");
  await page.getByRole("link", { name: "Beginnen" }).tap();
  await page.waitForURL("**/consent");
  await page.getByRole("button", { name: "Ich stimme zu" }).tap();
  await page.waitForURL("**/play");
  await waitForGame(page);
  const sessionId = await page.locator("#game").getAttribute("data-session-id");
  await page.locator("#start-button").tap();
  await waitForState(page, (s) => s.stage === "training" && s.step >= 1, "training", 60_000);
  await page.locator("#ready-button").tap();
  await waitForState(page, (s) => s.stage === "finished", "the end of the test", 40_000);
  const onward = page.locator("#to-survey");
  await onward.waitFor({ state: "visible", timeout: 30_000 });
  assert.equal((await onward.textContent()).trim(), "Weiter zum Fragebogen");
  await onward.tap();
  await page.waitForURL("**/survey");
  assert.equal(await page.locator("h1").textContent(), "Zu Ihrer Erfahrung");
  assert.match(await page.locator("main").textContent(), /Es hat mir Spaß gemacht, Sophie zu unterrichten\./);
  await shoot(page, "survey-phone-de.png");
  const names = await page.locator("fieldset.item input[type=radio]").evaluateAll((inputs) => [...new Set(inputs.map((i) => i.name))]);
  assert.equal(names.length, 18);
  for (const name of names) await page.locator(`input[name="${name}"][value="5"]`).tap();
  await page.getByRole("button", { name: "Meine Antworten senden" }).tap();
  await page.waitForURL(/\/(raffle|thanks)$/);
  if (page.url().endsWith("/raffle")) {
    await page.getByRole("link", { name: "Nein, danke, ich bin fertig" }).tap();
    await page.waitForURL("**/thanks");
  }
  assert.equal(await page.locator("h1").textContent(), "Vielen Dank!");
  await context.close();

  const sessions = await (await fetch(`${server.url}/admin/api/sessions`, { headers: { Authorization: `Bearer ${server.token}` } })).json();
  const row = sessions.sessions.find((s) => s.session_id === sessionId);
  assert.ok(row, "the German session is listed");
  assert.equal(row.stage, "surveyed");
  const csv = await (await fetch(`${server.url}/admin/export/sessions.csv`, { headers: { Authorization: `Bearer ${server.token}` } })).text();
  const [columns, ...rows] = parseCsv(csv);
  const mine = rows.find((cells) => cells[columns.indexOf("session_id")] === sessionId);
  assert.equal(mine[columns.indexOf("language")], "de", "the session is recorded as German");
  await server.stop();
});

test("every screenshot the documents cite was written by this run", () => {
  const cited = new Map();
  for (const file of readdirSync(DOCS).filter((f) => f.endsWith(".md"))) {
    for (const [, name] of readFileSync(join(DOCS, file), "utf8").matchAll(/screenshots\/([\w.-]+\.png)/g)) {
      cited.set(name, [...(cited.get(name) ?? []), file]);
    }
  }
  assert.ok(cited.size > 0, "the documents cite screenshots");
  const stale = [...cited].filter(([name]) => !written.has(name)).map(([name, files]) => `${name} (in ${files.join(", ")})`);
  assert.deepEqual(stale, [], "cited but not written by this run");
  const uncited = [...written.keys()].filter((name) => !cited.has(name));
  assert.deepEqual(uncited, [], "written but cited by no document");
});
