// Participants from recruitment platforms, in Chromium, through the real
// server: a Prolific participant from the study URL to the completion
// redirect (caught, never sent: the platform's host resolves nowhere), one
// who declines, the same PROLIFIC_PID again, a browser without WebAssembly
// (offered the way back before consenting); an MTurk preview and an
// accepted assignment whose externalSubmit form is posted to a local
// stand-in for MTurk.
import assert from "node:assert/strict";
import { createServer } from "node:http";
import { after, before, test } from "node:test";

import { browserForTests, drag, startTraining, waitFor, waitForGame, waitForState } from "./helpers.mjs";
import { startServer } from "./servers.mjs";

const browser = browserForTests();

const PID = "5f1e2d3c4b5a69788796a5b4";
const STUDY = "60aabbccddeeff0011223344";
const SESSION = "61aabbccddeeff0011223355";
const COMPLETE = "https://app.prolific.com/submissions/complete";

// A quick game: Sophie acts every 300 ms, so that her test is soon over.
const QUICK = `
raffle = { enabled = false }
assignment_seed = 13
[timing]
action_ms = 300
reward_window_ms = 600
guidance_wait_ms = 600
gaze_ms_per_object = 300
batch_interval_ms = 500
`;

const PROLIFIC_STUDY = `${QUICK}
[recruitment]
platform = "prolific"
[recruitment.codes]
completed = "C1DONE"
no_consent = "NOCONSENT"
withdrew = "WITHDREW"
already_took_part = "REPEAT"
unsupported_browser = "NOWASM"
`;

const mturkStudy = (standIn) => `${QUICK}
[recruitment]
platform = "mturk"
submit_to = ["${standIn}"]
[recruitment.codes]
completed = "MTDONE"
`;

function prolificUrl(server, pid = PID) {
  return `${server.url}/?PROLIFIC_PID=${pid}&STUDY_ID=${STUDY}&SESSION_ID=${SESSION}`;
}

/// MTurk's endpoint, standing in: records each externalSubmit it is sent.
function mturkStandIn() {
  const submissions = [];
  const server = createServer((request, response) => {
    let body = "";
    request.on("data", (chunk) => (body += chunk));
    request.on("end", () => {
      submissions.push({ method: request.method, path: request.url, form: new URLSearchParams(body) });
      response.writeHead(200, { "content-type": "text/html" });
      response.end("<!doctype html><title>MTurk stand-in</title><p id='mturk'>Assignment received.</p>");
    });
  });
  return new Promise((resolve) => {
    server.listen(0, "127.0.0.1", () => {
      const origin = `http://127.0.0.1:${server.address().port}`;
      resolve({ origin, submissions, close: () => new Promise((done) => server.close(done)) });
    });
  });
}

/// Waits for the browser to be sent to the platform and returns that URL.
/// The navigation itself fails (the host resolves nowhere): that is the catch.
async function sentTo(page, prefix, action) {
  const request = page.waitForRequest((r) => r.url().startsWith(prefix), { timeout: 60_000 });
  await action().catch((error) => {
    if (!/ERR_NAME_NOT_RESOLVED|net::|interrupted/.test(String(error))) throw error;
  });
  return new URL((await request).url());
}

/// In the game: trains a moment, says Sophie is ready, waits for her test
/// to end, and answers the questionnaire up to its button.
async function playAndAnswer(page) {
  await waitForGame(page);
  await startTraining(page);
  await drag(page, 400, 440, -60);
  await waitForState(page, (s) => s.rewards.some((r) => !r.practice), "a reward");
  await page.locator("#ready-button").click();
  await waitForState(page, (s) => s.stage === "finished", "the end of Sophie's test", 180_000);
  await page.locator("#to-survey").waitFor({ state: "visible", timeout: 30_000 });
  await page.locator("#to-survey").click();
  await page.waitForURL("**/survey");
  const names = await page.locator("fieldset.item input[type=radio]").evaluateAll((inputs) => [
    ...new Set(inputs.map((i) => i.name)),
  ]);
  for (const [i, name] of names.entries()) {
    await page.locator(`input[name="${name}"][value="${(i % 7) + 1}"]`).check();
  }
}

async function sessionsStored(server) {
  const response = await fetch(`${server.url}/admin/export/participants.csv`, {
    headers: { Authorization: `Bearer ${server.token}` },
  });
  assert.equal(response.status, 200);
  return (await response.text()).trim().split("\n").slice(1);
}

let prolific;
let mturk;
let standIn;
before(async () => {
  standIn = await mturkStandIn();
  prolific = await startServer({ name: "prolific", study: PROLIFIC_STUDY });
  mturk = await startServer({ name: "mturk", study: mturkStudy(standIn.origin) });
});
after(async () => {
  await standIn?.close();
});

test("a Prolific participant goes from the study URL to the completion code; the same PROLIFIC_PID is refused after", async () => {
  const context = await browser().newContext({ viewport: { width: 1000, height: 1200 } });
  const page = await context.newPage();
  await page.goto(prolificUrl(prolific));
  await page.getByRole("link", { name: "Begin" }).click();
  await page.waitForURL(/\/consent\?PROLIFIC_PID=/);
  await page.getByRole("button", { name: "I agree" }).click();
  await page.waitForURL("**/play");
  await playAndAnswer(page);
  const done = await sentTo(page, COMPLETE, () => page.getByRole("button", { name: "Send my answers" }).click());
  assert.equal(done.searchParams.get("cc"), "C1DONE");

  const rows = await sessionsStored(prolific);
  assert.equal(rows.length, 1);
  assert.match(rows[0], new RegExp(`,prolific,${PID},${STUDY},${SESSION},.*,surveyed,true,`));
  await context.close();

  // The same PROLIFIC_PID in another browser: refused by the server, with
  // Prolific's code, and nothing new is stored.
  const again = await browser().newContext();
  const second = await again.newPage();
  const refused = await sentTo(second, COMPLETE, () => second.goto(prolificUrl(prolific)));
  assert.equal(refused.searchParams.get("cc"), "REPEAT");
  assert.equal((await sessionsStored(prolific)).length, 1);
  await again.close();
});

test("a Prolific participant who declines consent goes back with the no-consent code, and nothing is stored", async () => {
  const context = await browser().newContext();
  const page = await context.newPage();
  await page.goto(prolificUrl(prolific, "0123456789abcdef01234567"));
  await page.getByRole("link", { name: "Begin" }).click();
  await page.waitForURL(/\/consent\?/);
  const back = await sentTo(page, COMPLETE, () => page.getByRole("button", { name: "No thanks" }).click());
  assert.equal(back.searchParams.get("cc"), "NOCONSENT");
  assert.ok(!(await sessionsStored(prolific)).some((row) => row.includes("0123456789abcdef01234567")));
  await context.close();
});

test("a Prolific link without its ids gets a page that says what is wrong", async () => {
  const context = await browser().newContext();
  const page = await context.newPage();
  const response = await page.goto(`${prolific.url}/?PROLIFIC_PID=${PID}`);
  assert.equal(response.status(), 400);
  await assert.doesNotReject(page.getByText("STUDY_ID, SESSION_ID").waitFor());
  await context.close();
});

test("a browser without WebAssembly is offered the way back to Prolific with the unsupported-browser code", async () => {
  const context = await browser().newContext();
  await context.addInitScript(() => {
    delete globalThis.WebAssembly;
  });
  const page = await context.newPage();
  await page.goto(prolificUrl(prolific, "fedcba9876543210fedcba98"));
  await page.locator("#unsupported").waitFor();
  assert.ok(await page.locator("#begin").isHidden(), "no way into a game that cannot start");
  const back = await sentTo(page, COMPLETE, () => page.getByRole("link", { name: "go back to Prolific" }).click());
  assert.equal(back.searchParams.get("cc"), "NOWASM");
  assert.ok(!(await sessionsStored(prolific)).some((row) => row.includes("fedcba9876543210fedcba98")));
  await context.close();
});

test("an MTurk preview starts no session; an accepted assignment ends with the externalSubmit form posted", async () => {
  const context = await browser().newContext({ viewport: { width: 1000, height: 1200 } });
  const page = await context.newPage();
  await page.goto(`${mturk.url}/?assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE&hitId=3HITXYZ`);
  await page.locator("#preview").waitFor();
  assert.match(await page.locator("#preview").textContent(), /Accept the HIT to begin/);
  assert.equal(await page.getByRole("link", { name: "Begin" }).count(), 0, "no way in from a preview");
  assert.equal((await sessionsStored(mturk)).length, 0);

  // The worker accepts: MTurk loads the HIT again with the assignment.
  const accepted = new URLSearchParams({
    assignmentId: "3ASSIGNONE",
    hitId: "3HITXYZ",
    workerId: "A1WORKER",
    turkSubmitTo: standIn.origin,
  });
  await page.goto(`${mturk.url}/?${accepted}`);
  await page.getByRole("link", { name: "Begin" }).click();
  await page.getByRole("button", { name: "I agree" }).click();
  await page.waitForURL("**/play");
  await playAndAnswer(page);
  await page.getByRole("button", { name: "Send my answers" }).click();
  // The thanks page posts the answer form by itself, to the stand-in.
  await page.locator("#mturk").waitFor({ timeout: 30_000 });
  // (The browser may also ask the stand-in for a favicon.)
  const posted = () => standIn.submissions.filter((s) => s.method === "POST");
  await waitFor(() => posted().length === 1, "the externalSubmit");
  const [submission] = posted();
  assert.equal(submission.path, "/mturk/externalSubmit");
  assert.equal(submission.form.get("assignmentId"), "3ASSIGNONE");
  assert.equal(submission.form.get("completion_code"), "MTDONE");
  const rows = await sessionsStored(mturk);
  assert.equal(rows.length, 1);
  assert.match(rows[0], /,mturk,A1WORKER,3HITXYZ,3ASSIGNONE,/);
  await context.close();
});
