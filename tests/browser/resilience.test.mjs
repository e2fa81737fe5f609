// The log survives a network cut and a reload mid-training: afterwards the
// server has every message exactly once and the steps are contiguous.
import assert from "node:assert/strict";
import { test } from "node:test";

import {
  browserForTests,
  checkLog,
  drag,
  participant,
  sessionLog,
  startTraining,
  state,
  storedOutbox,
  waitForGame,
  waitForState,
} from "./helpers.mjs";

const browser = browserForTests();

const API = "**/api/sessions/**";

test("a network cut and a reload mid-training lose nothing and duplicate nothing", async () => {
  const { context, page, sessionId } = await participant(browser());
  let given = 0;
  await startTraining(page);
  await drag(page, 400, 440, -50);
  given++;
  await waitForState(page, (s) => s.unacked_events === 0 && s.acked_seq >= 1, "the first batches acknowledged");

  // The network goes away for a stretch; teaching goes on.
  await page.route(API, (route) => route.abort("internetdisconnected"));
  await drag(page, 400, 440, 60);
  given++;
  const cut = await waitForState(page, (s) => s.failures >= 2 && s.unacked_events > 0, "failed attempts", 60_000);
  assert.equal(cut.stage, "training", "Sophie goes on while the network is away");
  await drag(page, 400, 440, -40);
  given++;
  await page.unroute(API);
  await waitForState(page, (s) => s.unacked_events === 0 && s.failures === 0, "everything acknowledged", 60_000);

  // Cut again and reload while events are unacknowledged: localStorage
  // keeps them, and the reloaded page resumes from the server's log.
  await page.route(API, (route) => route.abort("internetdisconnected"));
  await drag(page, 400, 440, 80);
  given++;
  const beforeReload = await waitForState(
    page,
    (s) => s.rewards.length === given && s.unacked_events > 0,
    "the reward taken but not acknowledged",
  );
  const stepBefore = beforeReload.step;
  const stored = await storedOutbox(page, sessionId);
  assert.ok(stored && stored.includes('"reward"'), "unacknowledged events are in localStorage");
  await page.reload();
  await waitForState(page, (s) => s.stage === "loading", "the reloaded page waiting for the server");
  await page.unroute(API);
  await waitForGame(page);
  let s = await state(page);
  assert.equal(s.stage, "training", "the reloaded page resumes training");
  assert.ok(s.step >= stepBefore, `resumed at step ${s.step}, was ${stepBefore}`);
  await waitForState(page, (s) => s.unacked_events === 0, "the kept events sent", 60_000);
  assert.equal(await storedOutbox(page, sessionId), null);

  // Training goes on after the reload, then the test.
  await waitForState(page, (s) => s.step > stepBefore + 1, "Sophie acting after the reload", 60_000);
  await drag(page, 400, 440, 50);
  given++;
  await page.locator("#ready-button").click();
  s = await waitForState(page, (s) => s.stage === "finished" && s.all_acknowledged, "the end", 180_000);
  await page.locator("#to-survey").waitFor({ state: "visible" });

  const log = await sessionLog(page, sessionId);
  const events = log.body.events;
  checkLog(assert, events, { finished: true });
  assert.equal(events.filter((e) => e.type === "reward").length, given, "every reward once");
  const steps = events.filter((e) => e.type === "action").map((e) => e.step);
  assert.deepEqual(steps, steps.map((_, i) => i), "action steps are 0, 1, 2, ...");
  assert.equal(log.body.next_seq > 0, true);
  await context.close();
});
