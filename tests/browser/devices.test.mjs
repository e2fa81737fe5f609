// A whole participant on a phone, teaching by touch, and a whole participant
// with the keyboard alone. Each way of teaching must be stored as the very
// events the mouse sends (`docs/devices.md`).
import assert from "node:assert/strict";
import { test } from "node:test";

import {
  BASE_URL,
  browserForTests,
  canvasPoint,
  checkLog,
  drag,
  exportedEvents,
  objectCentre,
  rightClick,
  sessionLog,
  state,
  waitFor,
  waitForGame,
  waitForState,
} from "./helpers.mjs";
import { startServer } from "./servers.mjs";

const browser = browserForTests();

const GUIDED = ["guidance", "gaze-guide"];
const PHONE = { viewport: { width: 390, height: 844 }, hasTouch: true, isMobile: true, deviceScaleFactor: 2 };

/// Whether the page is wider than the phone (it must not be: a mobile
/// browser would widen its layout to fit, or scroll sideways).
async function scrollsSideways(page) {
  return page.evaluate((width) => document.documentElement.scrollWidth > width, PHONE.viewport.width);
}

/// Fresh phone participants until one is in a condition with guidance,
/// each going intro -> consent -> play by taps.
async function phoneParticipant() {
  for (let i = 0; i < 12; i++) {
    const context = await browser().newContext(PHONE);
    const page = await context.newPage();
    await page.goto(BASE_URL + "/");
    assert.equal(await scrollsSideways(page), false, "the introduction fits the phone");
    await page.getByRole("link", { name: "Begin" }).tap();
    await page.waitForURL("**/consent");
    assert.equal(await scrollsSideways(page), false, "the consent form fits the phone");
    await page.getByRole("button", { name: "I agree" }).tap();
    await page.waitForURL("**/play");
    await waitForGame(page);
    const game = page.locator("#game");
    const condition = await game.getAttribute("data-condition");
    if (GUIDED.includes(condition)) {
      return { context, page, condition, sessionId: await game.getAttribute("data-session-id") };
    }
    await context.close();
  }
  throw new Error("no session with guidance after 12 consents");
}

/// A finger on the canvas through the DevTools protocol, as a touch screen
/// sends it (the browser makes pointer events of type "touch" of it).
function finger(cdp) {
  const touch = (type, points) => cdp.send("Input.dispatchTouchEvent", { type, touchPoints: points });
  return {
    down: (p) => touch("touchStart", [{ x: p.x, y: p.y }]),
    move: (p) => touch("touchMove", [{ x: p.x, y: p.y }]),
    up: () => touch("touchEnd", []),
  };
}

/// The page point (whole CSS pixels, as touch points are) of a canvas point.
async function pixelPoint(page, x, y) {
  const p = await canvasPoint(page, x, y);
  return { x: Math.round(p.x), y: Math.round(p.y), scale: p.scale };
}

/// A touch drag of `dy` whole CSS pixels (negative is up) from (x, y) of the canvas.
async function touchDrag(page, hand, x, y, dy) {
  const from = await pixelPoint(page, x, y);
  await hand.down(from);
  for (let i = 1; i <= 6; i++) await hand.move({ x: from.x, y: from.y + Math.round((dy * i) / 6) });
  await hand.up();
  return from;
}

/// The same drag with the mouse.
async function mouseDrag(page, x, y, dy) {
  const from = await pixelPoint(page, x, y);
  await page.mouse.move(from.x, from.y);
  await page.mouse.down();
  for (let i = 1; i <= 6; i++) await page.mouse.move(from.x, from.y + Math.round((dy * i) / 6));
  await page.mouse.up();
}

/// Waits while Sophie waits with time to spare, so that a message lands in
/// the cycle it is meant for.
function sophieWaits(page) {
  return waitForState(page, (s) => s.phase === "wait" && s.phase_left_ms > 700, "Sophie waiting", 120_000);
}

/// The stored fields of a participant's message, without its time and number.
function message(e) {
  const { t_ms, received_at, seq, step, state, ...rest } = e;
  return rest;
}

test("a phone participant teaches by touch, stored as the mouse's events, and finishes", async () => {
  const { context, page, sessionId } = await phoneParticipant();
  assert.equal(await scrollsSideways(page), false, "the game page fits the phone");
  const box = await page.locator("#scene").boundingBox();
  assert.ok(box.width <= 390 && box.width > 300, `the canvas is scaled to the screen: ${box.width}`);
  assert.ok(Math.abs(box.height / box.width - 0.75) < 0.01, "and keeps its shape");
  // The instructions speak of fingers here, and of the keyboard always.
  assert.ok(await page.locator("#instructions-feedback .on-touch").isVisible());
  assert.ok(await page.locator("#instructions-feedback .on-mouse").isHidden());
  assert.match(await page.locator("#instructions-guidance").textContent(), /keyboard/);

  const cdp = await context.newCDPSession(page);
  const hand = finger(cdp);
  await page.locator("#start-button").tap();
  await waitForState(page, (s) => s.stage === "training" && s.step >= 1, "training", 60_000);

  // A touch drag and a mouse drag of the same length: one reward each, equal.
  await sophieWaits(page);
  // 30 CSS pixels up on a canvas shown at `scale` is 30 / scale logical pixels.
  const { scale } = await touchDrag(page, hand, 400, 440, -30);
  await mouseDrag(page, 400, 440, -30);
  let s = await waitForState(page, (s) => s.rewards.length === 2, "two rewards");
  const expected = Math.round((30 / scale / 120) * 100) / 100;
  assert.ok(Math.abs(s.rewards[0].value - expected) <= 0.01, `the finger's drag maps after scaling: ${s.rewards[0].value}, ${expected}`);

  // A long press on an object and a right-click on it: the same guidance.
  s = await sophieWaits(page);
  const target = s.objects[0].name;
  const centre = await canvasPoint(page, objectCentre(s, target).x, objectCentre(s, target).y);
  await hand.down(centre);
  s = await waitForState(page, (s) => s.guidance.length === 1, "the long press to guide");
  assert.equal(s.guidance[0].object, target);
  assert.equal(s.dragging, false, "a long press sends no feedback");
  await hand.up();
  await rightClick(page, objectCentre(s, target).x, objectCentre(s, target).y);
  await waitForState(page, (s) => s.guidance.length === 2, "the right-click's guidance");

  // Ready, the test within its 20 s, the score.
  await page.locator("#ready-button").tap();
  await waitForState(page, (s) => s.stage === "finished", "the end of the test", 40_000);
  await page.locator("#to-survey").waitFor({ state: "visible", timeout: 30_000 });

  const events = (await sessionLog(page, sessionId)).body.events;
  checkLog(assert, events, { finished: true });
  const rewards = events.filter((e) => e.type === "reward").map(message);
  const guidance = events.filter((e) => e.type === "guidance").map(message);
  assert.equal(rewards.length, 2);
  assert.deepEqual(rewards[0], rewards[1], "touch and mouse feedback are stored alike");
  assert.equal(guidance.length, 2);
  assert.deepEqual(guidance[0], guidance[1], "a long press and a right-click are stored alike");
  const exported = (await exportedEvents()).filter((r) => r.session_id === sessionId && r.type === "reward");
  assert.deepEqual(exported.map((r) => Number(r.value)), [rewards[0].value, rewards[0].value], "the export has both");

  // The questionnaire fits the phone too, and takes taps.
  await page.locator("#to-survey").tap();
  await page.waitForURL("**/survey");
  assert.equal(await scrollsSideways(page), false, "the questionnaire fits the phone");
  const names = await page.locator("fieldset.item input[type=radio]").evaluateAll((inputs) => [
    ...new Set(inputs.map((i) => i.name)),
  ]);
  for (const name of names) await page.locator(`input[name="${name}"][value="4"]`).tap();
  await page.getByRole("button", { name: "Send my answers" }).tap();
  await page.waitForURL(/\/(raffle|thanks)$/);
  assert.equal(await scrollsSideways(page), false, "the page after the questionnaire fits the phone");
  await context.close();
});

/// Presses Tab until the focused element satisfies `wanted` (run in the page
/// on `document.activeElement`); returns how many presses it took.
async function tabTo(page, wanted, what, shift = false, arg = null) {
  for (let i = 0; i < 60; i++) {
    if (await page.evaluate(wanted, arg)) return i;
    await page.keyboard.press(shift ? "Shift+Tab" : "Tab");
  }
  throw new Error(`Tab never reached ${what}`);
}

const onScene = () => document.activeElement?.id === "scene";

test("a participant plays the whole study with the keyboard alone", async () => {
  let context, page, condition, sessionId;
  for (let i = 0; i < 12; i++) {
    context = await browser().newContext({ viewport: { width: 1000, height: 1000 } });
    page = await context.newPage();
    await page.goto(BASE_URL + "/");
    await tabTo(page, () => document.activeElement?.textContent?.trim() === "Begin", "Begin");
    await page.keyboard.press("Enter");
    await page.waitForURL("**/consent");
    await tabTo(page, () => document.activeElement?.textContent?.trim() === "I agree", "I agree");
    await page.keyboard.press("Enter");
    await page.waitForURL("**/play");
    await waitForGame(page);
    condition = await page.locator("#game").getAttribute("data-condition");
    sessionId = await page.locator("#game").getAttribute("data-session-id");
    if (GUIDED.includes(condition)) break;
    await context.close();
    context = undefined;
  }
  assert.ok(context, "a session with guidance");

  // The kitchen takes the focus, shows it, and says which keys it takes.
  await tabTo(page, onScene, "the kitchen");
  const outline = await page.evaluate(() => getComputedStyle(document.activeElement).outlineStyle);
  assert.notEqual(outline, "none", "the kitchen's focus is visible");
  assert.match(await page.locator("#keyboard-help").textContent(), /arrow/);
  assert.match(await page.locator("#instructions-feedback").textContent(), /keyboard/);

  // Start, then back into the kitchen to teach.
  await tabTo(page, () => document.activeElement?.id === "start-button", "Start");
  await page.keyboard.press("Enter");
  await waitForState(page, (s) => s.stage === "training" && s.step >= 1, "training", 60_000);
  assert.ok(await page.locator("#start-button").isHidden(), "Start is gone once pressed");
  assert.equal(await page.evaluate(() => document.activeElement?.id), "ready-button", "the focus moved to Ready");
  await tabTo(page, onScene, "the kitchen", true);

  await sophieWaits(page);
  const scroll = await page.evaluate(() => window.scrollY);
  await page.keyboard.press("ArrowUp");
  await page.keyboard.press("Shift+ArrowDown");
  let s = await waitForState(page, (s) => s.rewards.length === 2, "two rewards by key");
  assert.deepEqual(s.rewards.map((r) => r.value), [0.5, -1]);
  assert.equal(await page.evaluate(() => window.scrollY), scroll, "the arrows do not scroll the page");

  s = await sophieWaits(page);
  await page.keyboard.press("ArrowRight");
  const first = s.objects[0].name;
  // The text below the picture names the highlighted object (from the next frame on).
  await waitFor(
    async () => (await page.locator("#scene-text").textContent()).includes(`Highlighted: the ${first}`),
    "the highlight in words",
  );
  await page.keyboard.press("Enter");
  s = await waitForState(page, (s) => s.guidance.length === 1, "guidance by key");
  assert.equal(s.guidance[0].object, first);
  // The mouse's right-click on the same object, for comparison.
  await rightClick(page, objectCentre(s, first).x, objectCentre(s, first).y);
  await waitForState(page, (s) => s.guidance.length === 2, "the right-click's guidance");
  await drag(page, 400, 440, -60);
  await waitForState(page, (s) => s.rewards.length === 3, "the mouse's reward");

  // Ready, by key.
  await page.locator("#scene").focus();
  await tabTo(page, () => document.activeElement?.id === "ready-button", "Ready");
  await page.keyboard.press("Enter");
  await waitForState(page, (s) => s.stage === "finished", "the end of the test", 40_000);
  await page.locator("#to-survey").waitFor({ state: "visible", timeout: 30_000 });

  const events = (await sessionLog(page, sessionId)).body.events;
  checkLog(assert, events, { finished: true });
  const rewards = events.filter((e) => e.type === "reward").map(message);
  assert.deepEqual(rewards.map((r) => r.value), [0.5, -1, 0.5]);
  assert.deepEqual(rewards[0], rewards[2], "the Up key's reward is the mouse's");
  const guidance = events.filter((e) => e.type === "guidance").map(message);
  assert.deepEqual(guidance[0], guidance[1], "Enter's guidance is the right-click's");

  // The questionnaire by keyboard: Tab into each scale, an arrow chooses.
  await tabTo(page, () => document.activeElement?.id === "to-survey", "the survey link");
  await page.keyboard.press("Enter");
  await page.waitForURL("**/survey");
  const names = await page.locator("fieldset.item input[type=radio]").evaluateAll((inputs) => [
    ...new Set(inputs.map((i) => i.name)),
  ]);
  for (const name of names) {
    await tabTo(page, (name) => document.activeElement?.name === name, name, false, name);
    await page.keyboard.press("ArrowRight");
  }
  const checked = await page.locator("fieldset.item input[type=radio]:checked").count();
  assert.equal(checked, names.length, "every statement answered by key");
  await tabTo(page, () => document.activeElement?.type === "submit", "Send my answers");
  await page.keyboard.press("Enter");
  await page.waitForURL(/\/(raffle|thanks)$/);
  if (page.url().endsWith("/raffle")) {
    await tabTo(page, () => document.activeElement?.id === "email", "the email field");
    await page.keyboard.type(`keys-${sessionId.slice(0, 8)}@example.org`);
    await page.keyboard.press("Enter");
    await page.waitForURL("**/thanks");
  }
  await context.close();
});

test("the game speaks the page's language: German from the server's catalogue", async () => {
  const server = await startServer({ name: "devices-german", study: 'languages = ["de", "en"]\n' });
  const context = await browser().newContext({ viewport: { width: 1000, height: 1000 }, locale: "de-DE" });
  const page = await context.newPage();
  await page.goto(server.url + "/");
  await page.getByRole("link", { name: "Beginnen" }).click();
  await page.waitForURL("**/consent");
  await page.getByRole("button", { name: "Ich stimme zu" }).click();
  await page.waitForURL("**/play");
  await waitForGame(page);
  assert.equal(await page.locator("#ready-button").textContent(), "Sophie ist bereit!");
  assert.match(await page.locator("#scene-text").textContent(), /^Übung, Sophie lernt noch nicht\. Sophie steht mit leeren Händen vor dem Regal\./);
  assert.match(await page.locator("#keyboard-help").textContent(), /^Tasten: /);
  assert.match(await page.locator("#instructions-feedback").textContent(), /Mit der Tastatur/);
  // Nothing the game shows is an id the page lacked.
  const shown = await page.locator("#game").textContent();
  assert.doesNotMatch(shown, /game-[a-z]/, shown);
  assert.equal(await page.locator("#scene").getAttribute("aria-label"), "Sophies Küche (unten beschrieben)");
  await context.close();
  await server.stop();
});
