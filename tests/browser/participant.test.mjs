// A participant from the introduction to the raffle, teaching Sophie with
// real mouse drags and right-clicks; the server's stored log must then
// hold exactly what was taught.
import assert from "node:assert/strict";
import { test } from "node:test";

import {
  browserForTests,
  checkLog,
  drag,
  exportedEvents,
  objectCentre,
  participantIn,
  rightClick,
  sessionLog,
  state,
  waitFor,
  waitForState,
} from "./helpers.mjs";

const browser = browserForTests();

/// Right-clicks an object whose `seen` flag (as the agent would judge it
/// now) is `wanted`, while Sophie waits, until the game records such a
/// message; returns the object.
async function guide(page, wanted) {
  for (let attempt = 0; attempt < 20; attempt++) {
    const s = await waitForState(
      page,
      (s) => s.phase === "wait" && s.phase_left_ms > 500 && s.objects.some((o) => o.seen === wanted),
      `Sophie waiting with an object ${wanted ? "in" : "out of"} view`,
      120_000,
    );
    const target = s.objects.find((o) => o.seen === wanted);
    const before = s.guidance.length;
    const { x, y } = objectCentre(s, target.name);
    await rightClick(page, x, y);
    const after = await waitForState(page, (s) => s.guidance.length > before, "the guidance to be taken");
    const sent = after.guidance.at(-1);
    assert.equal(sent.object, target.name);
    if (sent.seen === wanted) return sent;
  }
  throw new Error(`could not guide with seen=${wanted}`);
}

test("a participant teaches Sophie, sees the score and reaches the raffle; the server keeps it all", async () => {
  const p = await participantIn(browser(), ["guidance", "gaze-guide"]);
  const { page, sessionId } = p;

  // The scene and its text alternative are there; nothing is logged yet.
  let s = await state(page);
  assert.equal(s.stage, "practice");
  assert.match(await page.locator("#scene-text").textContent(), /Sophie faces the shelf/);
  assert.equal(await page.locator("#scene-text").getAttribute("aria-live"), "polite");
  assert.equal(await page.locator("#to-survey").count(), 0, "no survey link before the game");
  assert.ok(await page.locator("#ready-button").isDisabled(), "Ready waits for Start");

  // Practice: messages show on screen and reach no agent.
  await drag(page, 400, 440, -70);
  const flour = objectCentre(s, "flour");
  await rightClick(page, flour.x, flour.y);
  s = await waitForState(page, (s) => s.rewards.length === 1 && s.guidance.length === 1, "practice messages");
  assert.ok(s.rewards[0].practice && s.guidance[0].practice);
  assert.equal(s.marks, 1, "the guidance square is drawn in practice");
  let log = await sessionLog(page, sessionId);
  assert.equal(log.status, 200);
  assert.deepEqual(log.body.events, [], "practice is not logged");

  // Start from the keyboard, with a visible focus ring.
  for (let i = 0; i < 40; i++) {
    if ((await page.evaluate(() => document.activeElement?.id)) === "start-button") break;
    await page.keyboard.press("Tab");
  }
  assert.equal(await page.evaluate(() => document.activeElement?.id), "start-button");
  const outline = await page.evaluate(() => getComputedStyle(document.activeElement).outlineStyle);
  assert.notEqual(outline, "none", "focus is visible");
  await page.keyboard.press("Enter");
  await waitForState(page, (s) => s.stage === "training", "training");
  assert.ok(await page.locator("#start-button").isHidden());

  // Feedback by real drags: up is positive, down negative, size by distance.
  await waitForState(page, (s) => s.step >= 1, "Sophie's first action", 60_000);
  await drag(page, 400, 440, -60);
  await drag(page, 400, 440, 90);
  s = await waitForState(page, (s) => s.rewards.filter((r) => !r.practice).length === 2, "two rewards");
  const rewards = s.rewards.filter((r) => !r.practice);
  assert.ok(Math.abs(rewards[0].value - 0.5) <= 0.03, `up 60 px is about +0.5: ${rewards[0].value}`);
  assert.ok(Math.abs(rewards[1].value + 0.75) <= 0.03, `down 90 px is about -0.75: ${rewards[1].value}`);

  // Guidance on an object Sophie faces, and on one she does not.
  const seen = await guide(page, true);
  const unseen = await guide(page, false);

  // "Sophie is Ready!" from the keyboard; the test runs visibly, then the score.
  await page.focus("#ready-button");
  await page.keyboard.press("Enter");
  await waitForState(page, (s) => s.stage === "testing" || s.stage === "finished", "the test");
  s = await waitForState(page, (s) => s.stage === "finished", "the end of the test", 180_000);
  await waitFor(async () => /Score: \d+/.test(await page.locator("#score").textContent()), "the score");
  await page.locator("#to-survey").waitFor({ state: "visible", timeout: 30_000 });
  assert.equal((await state(page)).all_acknowledged, true, "the link comes after the acknowledgement");

  // The stored log: the rewards, the guidance with its seen flags, the test.
  log = await sessionLog(page, sessionId);
  const events = log.body.events;
  checkLog(assert, events, { finished: true });
  const stored = events.filter((e) => e.type === "reward");
  assert.deepEqual(stored.map((e) => e.value), rewards.map((r) => r.value));
  assert.ok(stored[0].value > 0 && stored[1].value < 0);
  assert.ok(events.filter((e) => e.type === "action" && e.chosen_by === "greedy").length >= 1, "greedy test actions");
  const testEnd = events.at(-1);
  assert.equal(testEnd.score, s.score);
  assert.ok(["goal", "disaster", "truncated"].includes(testEnd.outcome));

  const exported = (await exportedEvents()).filter((r) => r.session_id === sessionId);
  assert.equal(exported.length, events.length, "the export has every event");
  const guidance = exported.filter((r) => r.type === "guidance");
  assert.deepEqual(
    guidance.map((r) => [r.object, r.seen]),
    [
      [seen.object, "true"],
      [unseen.object, "false"],
    ],
    "replay on the server agrees on what Sophie saw",
  );
  assert.deepEqual(
    exported.filter((r) => r.type === "reward").map((r) => Number(r.value)),
    rewards.map((r) => r.value),
  );
  assert.equal(exported.filter((r) => r.type === "test_end").length, 1);

  // The survey and the raffle.
  await page.locator("#to-survey").click();
  await page.waitForURL("**/survey");
  const names = await page.locator("fieldset.item input[type=radio]").evaluateAll((inputs) => [
    ...new Set(inputs.map((i) => i.name)),
  ]);
  assert.equal(names.length, 18);
  for (const [i, name] of names.entries()) {
    await page.locator(`input[name="${name}"][value="${(i % 7) + 1}"]`).check();
  }
  await page.getByRole("button", { name: "Send my answers" }).click();
  await page.waitForURL(/\/(raffle|thanks)$/);
  if (page.url().endsWith("/raffle")) {
    await page.locator("#email").fill(`sophie-${sessionId.slice(0, 8)}@example.org`);
    await page.getByRole("button", { name: "Enter the raffle" }).click();
    await page.waitForURL("**/thanks");
  }
  assert.deepEqual(p.problems, [], "no errors in the console");
  await p.context.close();
});
