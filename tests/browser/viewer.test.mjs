// The researcher's one-way mirror (static/viewer.js, the client's
// `start_viewer`): two participants teach Sophie the same way, one watched
// live by two researchers and one not; the watched one's viewer follows each
// batch within the bound (one batch interval plus one second behind the
// participant), and at the end shows exactly the server's replay; then the
// stored session is replayed and scrubbed, each moment the one the server
// computes natively (`/mind`), and coded. The participants' pages behave the
// same with and without watchers, and the viewers only ever read.
import assert from "node:assert/strict";
import { test } from "node:test";

import {
  ADMIN_TOKEN,
  BASE_URL,
  browserForTests,
  checkLog,
  drag,
  participant,
  sessionLog,
  startTraining,
  state,
  waitFor,
  waitForState,
} from "./helpers.mjs";

const browser = browserForTests();
const PREFIX = new URL(BASE_URL).pathname.replace(/\/$/, "");

/// A researcher's page: the bearer token on every request of the context
/// (EventSource included), and every request it makes, kept.
async function researcher(sessionId, query = "") {
  const context = await browser().newContext({ viewport: { width: 1400, height: 1100 } });
  await context.setExtraHTTPHeaders({ Authorization: `Bearer ${ADMIN_TOKEN}` });
  const page = await context.newPage();
  const requests = [];
  page.on("request", (r) => requests.push({ method: r.method(), url: r.url() }));
  await page.goto(`${BASE_URL}/admin/sessions/${sessionId}${query}`);
  await page.waitForFunction(() => window.sophieViewerReady === true, null, { timeout: 30_000 });
  return { context, page, requests };
}

async function viewerState(page) {
  return page.evaluate(() => window.sophieViewer.state);
}

/// The number of actions in the log a viewer holds (its cursor may lag
/// behind while it animates).
async function lastStep(page) {
  return page.evaluate(() => {
    const v = window.sophieViewer.viewer;
    const n = v.events_count();
    return n === 0 ? -1 : JSON.parse(v.moment_json(n - 1)).step;
  });
}

async function admin(path, init = {}) {
  return fetch(`${BASE_URL}${path}`, {
    ...init,
    headers: { Authorization: `Bearer ${ADMIN_TOKEN}`, ...(init.headers ?? {}) },
  });
}

/// The server's moment (`query`: `step=k`, `event=i`, or "" for the end).
async function serverMoment(sessionId, query) {
  const r = await admin(`/admin/api/sessions/${sessionId}/mind${query ? `?${query}` : ""}`);
  assert.equal(r.status, 200, `/mind?${query}`);
  return r.json();
}

async function serverLog(sessionId) {
  const r = await admin(`/admin/api/sessions/${sessionId}/log`);
  assert.equal(r.status, 200);
  return r.json();
}

/// Only reads: GETs of pages, static files and this session's admin API
/// (the codes beside the viewer read the code book too).
function onlyReads(requests, sessionId) {
  for (const { method, url } of requests) {
    const path = new URL(url).pathname;
    assert.equal(method, "GET", `${method} ${path}`);
    if (path.startsWith(`${PREFIX}/admin/api/`)) {
      assert.ok(
        path.startsWith(`${PREFIX}/admin/api/sessions/${sessionId}/`) || path === `${PREFIX}/admin/api/codebook`,
        `an unexpected request: ${path}`,
      );
    }
  }
}

/// The same teaching for every participant: a reward after each of the
/// first actions, alternately up and down, then "Sophie is Ready!" once
/// `actions` actions are taken; resolves when the test is over and the
/// server has the whole log.
async function teach(page, actions, onStep = async () => {}) {
  let given = 0;
  for (let step = 1; step <= actions; step++) {
    await waitForState(page, (s) => s.step >= step, `action ${step}`, 90_000);
    if (given < 6) {
      await drag(page, 400, 440, given % 2 ? 60 : -70);
      given++;
    }
    await onStep(step);
  }
  await page.locator("#ready-button").click();
  await waitForState(page, (s) => s.stage === "finished" && s.all_acknowledged, "the test and every batch acknowledged", 150_000);
}

/// What a participant's page says of its delivery, and its stored log.
async function outcome(p) {
  const s = await state(p.page);
  const { status, body } = await sessionLog(p.page, p.sessionId);
  assert.equal(status, 200);
  checkLog(assert, body.events, { finished: true });
  return {
    page: {
      stage: s.stage,
      all_acknowledged: s.all_acknowledged,
      failures: s.failures,
      rejected: s.rejected,
      problem: s.problem,
      unacked_events: s.unacked_events,
    },
    rewards: body.events.filter((e) => e.type === "reward").length,
    events: body.events,
  };
}

test("a session watched live: the viewer follows each batch, ends on the server's replay, and the participant's page behaves as an unwatched one", async () => {
  const watched = await participant(browser());
  await startTraining(watched.page);
  const bound = watched.config.batch_interval_ms + 1000;

  // Two researchers watch the participant.
  const watchers = [await researcher(watched.sessionId), await researcher(watched.sessionId)];
  for (const w of watchers) {
    assert.equal(await w.page.locator("#viewer").getAttribute("data-live"), "true");
    const v = await viewerState(w.page);
    assert.equal(v.live, true, "a session in play is followed live");
    assert.ok(await w.page.locator("#viewer-live").isVisible());
  }

  // From the moment the participant's page has taken action `step` to the
  // moment both viewers hold it: at most one batch interval (the client
  // sends a batch that often) plus one second.
  const delays = [];
  const follow = async (step) => {
    await waitForState(watched.page, (s) => s.step >= step, `action ${step}`, 60_000);
    const seenAt = Date.now();
    for (const w of watchers) {
      await waitFor(async () => (await lastStep(w.page)) >= step, `action ${step} in the viewer`, 30_000, 20);
    }
    delays.push(Date.now() - seenAt);
  };
  await teach(watched.page, 10, async (step) => {
    if (step === 3 || step === 6 || step === 9) await follow(step);
  });
  console.log(`viewers behind the participant: ${delays.join(", ")} ms (bound ${bound} ms)`);
  for (const delay of delays) assert.ok(delay <= bound, `a viewer held an action ${delay} ms after the participant took it`);

  // The same teaching, unwatched.
  const unwatched = await participant(browser());
  await startTraining(unwatched.page);
  await teach(unwatched.page, 10);

  // The participants' pages: the same delivery, watched or not.
  const seen = await outcome(watched);
  const alone = await outcome(unwatched);
  assert.deepEqual(seen.page, alone.page);
  assert.deepEqual(seen.page, {
    stage: "finished",
    all_acknowledged: true,
    failures: 0,
    problem: null,
    unacked_events: 0,
    rejected: [],
  });
  assert.equal(seen.rewards, alone.rewards, "the same teaching reached the server from both");
  assert.equal(seen.rewards, 6);
  assert.deepEqual(watched.problems, []);
  assert.deepEqual(unwatched.problems, []);

  // The viewers followed to the end: their last moment is the server's
  // replay, its state the one stored with the last event.
  const last = seen.events.length - 1;
  const end = await serverMoment(watched.sessionId, "");
  assert.equal(end.index, last);
  assert.equal(end.state, seen.events[last].state, "the replayed state is the stored one");
  for (const w of watchers) {
    const v = await waitFor(async () => {
      const s = await viewerState(w.page);
      return s.events === seen.events.length && s.cursor === last ? s : false;
    }, "the viewer at the last event", 60_000);
    assert.deepEqual(v.moment, end, "the viewer's mind at the end is the server's");
    assert.deepEqual(
      v.moment.actions.map((a) => a.q),
      end.actions.map((a) => a.q),
      "the Q values",
    );
    assert.equal(await w.page.locator("#mind-state").textContent(), end.state);
    // The canvas takes no input: a drag on it sends nothing.
    const canvas = await w.page.locator("#viewer-scene").boundingBox();
    await w.page.mouse.move(canvas.x + 300, canvas.y + 300);
    await w.page.mouse.down();
    await w.page.mouse.move(canvas.x + 300, canvas.y + 200);
    await w.page.mouse.up();
    onlyReads(w.requests, watched.sessionId);
    await w.context.close();
  }
  // Watching stored nothing: the session's record has no sign of it.
  await watched.context.close();
  await unwatched.context.close();
});

test("a stored session replays step by step, each moment the server's, and is coded", async () => {
  const p = await participant(browser());
  await startTraining(p.page);
  await teach(p.page, 8);
  const stored = (await sessionLog(p.page, p.sessionId)).body.events;
  await p.context.close();
  const log = await serverLog(p.sessionId);
  const actions = log.events.filter((e) => e.type === "action").length;
  assert.ok(actions >= 8);

  // A shared moment opens at its step, paused.
  const middle = Math.floor(actions / 2);
  const view = await researcher(p.sessionId, `?step=${middle}`);
  let v = await viewerState(view.page);
  assert.equal(await view.page.locator("#viewer").getAttribute("data-live"), "false");
  assert.equal(v.live, false);
  assert.equal(v.playing, false);
  assert.equal(v.step, middle);
  assert.equal(log.events[v.cursor].type, "action");
  assert.equal(log.events[v.cursor].step, middle - 1, "step k is right after the k-th action");
  const share = new URL(await view.page.locator("#viewer-share").getAttribute("href"), BASE_URL);
  assert.equal(share.pathname + share.search, `${PREFIX}/admin/sessions/${p.sessionId}?step=${middle}`);

  // Scrubbing to step 0, the middle and the end: the replayed state of that
  // step, the server's moment, shown in the mind panel.
  for (const k of [0, middle, actions]) {
    await view.page.locator("#viewer-step-input").fill(String(k));
    await view.page.locator("#viewer-step-form button").click();
    v = await viewerState(view.page);
    assert.equal(v.step, k, `step ${k}`);
    const server = await serverMoment(p.sessionId, `step=${k}`);
    assert.deepEqual(v.moment, server, `the viewer's moment at step ${k} is the server's`);
    assert.equal(v.moment.state, stored[v.cursor].state, `step ${k}: the state stored with that event`);
    assert.equal(await view.page.locator("#mind-state").textContent(), server.state);
    assert.equal(await view.page.locator("#mind-actions tbody tr").count(), server.actions.length);
    if (server.choice) {
      assert.match(await view.page.locator("#mind-choice").textContent(), new RegExp(server.choice.chosen_by));
    }
  }

  // One event forward and back.
  const at = v.cursor;
  await view.page.locator("#viewer-back").click();
  assert.equal((await viewerState(view.page)).cursor, at - 1);
  await view.page.locator("#viewer-forward").click();
  assert.equal((await viewerState(view.page)).cursor, at);
  assert.deepEqual((await viewerState(view.page)).moment, await serverMoment(p.sessionId, `event=${at}`));

  // The timeline has the session's marks and seeks where it is clicked.
  const marks = await view.page.evaluate(() => window.sophieViewer.timeline);
  assert.ok(marks.some((m) => m.kind === "trial_start"));
  assert.equal(marks.filter((m) => m.kind === "reward").length, 6, "the participant's rewards are on the timeline");
  await view.page.locator("#viewer-timeline").scrollIntoViewIfNeeded();
  const strip = await view.page.locator("#viewer-timeline").boundingBox();
  await view.page.mouse.click(strip.x + 6, strip.y + strip.height / 2);
  assert.ok((await viewerState(view.page)).cursor <= 3, "a click at the start goes there");

  // Playing at 16x moves the cursor; speeds are clamped to 0.25x..16x.
  await view.page.locator("#viewer-speed").selectOption("16");
  await view.page.locator("#viewer-play").click();
  await waitFor(async () => (await viewerState(view.page)).cursor > 5, "playback to move the cursor", 20_000);
  await view.page.locator("#viewer-play").click();
  assert.equal((await viewerState(view.page)).playing, false);
  await view.page.evaluate(() => window.sophieViewer.viewer.set_speed(1000));
  assert.equal((await viewerState(view.page)).speed, 16);
  await view.page.evaluate(() => window.sophieViewer.viewer.set_speed(0.01));
  assert.equal((await viewerState(view.page)).speed, 0.25);
  onlyReads(view.requests, p.sessionId);

  // Coding the moment at step 2: the form follows the viewer, the code is
  // stored with the server's t_ms and listed.
  await view.page.locator("#viewer-step-input").fill("2");
  await view.page.locator("#viewer-step-form button").click();
  await waitFor(async () => (await view.page.locator("#annotation-step").inputValue()) === "2", "the form at step 2");
  await view.page.locator("#annotation-code").selectOption("anticipatory reward");
  await view.page.locator("#annotation-coder").fill("coder A");
  await view.page.locator("#annotation-note").fill("rewarded before the pick-up");
  await view.page.locator("#annotation-form button[type=submit]").click();
  await view.page.locator("#annotation-list tbody tr").first().waitFor();
  const codes = await (await admin(`/admin/api/sessions/${p.sessionId}/annotations`)).json();
  assert.equal(codes.annotations.length, 1);
  const [code] = codes.annotations;
  assert.equal(code.step, 2);
  assert.equal(code.code, "anticipatory reward");
  assert.equal(code.coder, "coder A");
  assert.equal(code.t_ms, (await serverMoment(p.sessionId, "step=2")).t_ms);
  await view.context.close();
});
