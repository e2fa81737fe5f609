// Each condition's page shows its own instructions and only its own
// controls; a screenshot of each condition's scene is kept as an artifact.
import assert from "node:assert/strict";
import { statSync } from "node:fs";
import { test } from "node:test";

import {
  ALL_CONDITIONS,
  browserForTests,
  countPixels,
  distinctColours,
  objectCentre,
  participant,
  rightClick,
  screenshot,
  state,
  waitForState,
} from "./helpers.mjs";

const browser = browserForTests();

const GUIDANCE_YELLOW = [255, 205, 0];

test("each condition shows its own instructions and controls, and a scene", async () => {
  const found = new Map();
  for (let i = 0; i < 16 && found.size < ALL_CONDITIONS.length; i++) {
    const p = await participant(browser());
    if (found.has(p.condition)) {
      await p.context.close();
      continue;
    }
    found.set(p.condition, true);
    await checkCondition(p);
    await p.context.close();
  }
  assert.deepEqual([...found.keys()].sort(), [...ALL_CONDITIONS].sort(), "every condition was reached");
});

async function checkCondition({ page, condition, config, problems }) {
  const guided = condition === "guidance" || condition === "gaze-guide";
  const has = async (id) => (await page.locator(id).count()) === 1;
  assert.ok(await has("#instructions-game"), condition);
  assert.ok(await has("#instructions-feedback"), condition);
  assert.equal(await has("#instructions-guidance"), guided, `${condition}: guidance instructions`);
  assert.equal(await has("#instructions-object-rewards"), config.object_rewards, `${condition}: object rewards`);
  const gazeText = /looks at the objects/.test(await page.locator("main").textContent());
  assert.equal(gazeText, condition === "gaze-guide", `${condition}: the gaze is explained only in gaze-guide`);

  // The browser's menu never opens on the canvas.
  await page.evaluate(() => {
    window.__menus = [];
    document.addEventListener("contextmenu", (e) => window.__menus.push(e.defaultPrevented));
  });

  await page.locator("#start-button").click();
  let s = await waitForState(page, (s) => s.stage === "training" && s.phase === "wait", `${condition}: training`);
  const tray = objectCentre(s, "tray");
  await rightClick(page, tray.x, tray.y);
  s = await waitForState(page, (s) => s.updates > 0, "a frame");
  if (guided) {
    s = await waitForState(page, (s) => s.marks === 1 && s.guidance.length === 1, `${condition}: the guidance square`);
    assert.ok((await countPixels(page, GUIDANCE_YELLOW)) > 100, `${condition}: the yellow square is drawn`);
  } else {
    // Give the game a few frames to (not) react.
    const updates = s.updates;
    s = await waitForState(page, (s) => s.updates > updates + 5, "more frames");
    assert.equal(s.marks, 0, `${condition}: no guidance square`);
    assert.equal(s.guidance.length, 0, `${condition}: no guidance message`);
    assert.equal(await countPixels(page, GUIDANCE_YELLOW), 0, `${condition}: no yellow on the canvas`);
  }
  assert.deepEqual(await page.evaluate(() => window.__menus), [true], "the context menu was suppressed");

  if (condition === "gaze-guide") {
    await waitForState(page, (s) => s.phase === "wait", "a gaze", 30_000);
  }
  const path = await screenshot(page, `scene-${condition}.png`);
  assert.ok(statSync(path).size > 5_000, `${condition}: the screenshot has content`);
  assert.ok((await distinctColours(page)) > 20, `${condition}: the scene is not blank`);
  assert.deepEqual(problems, [], `${condition}: no errors in the console`);
  s = await state(page);
  assert.equal(s.condition, condition);
}
