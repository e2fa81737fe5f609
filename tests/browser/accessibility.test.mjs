// axe-core on every page a participant sees: the introduction, the consent
// form, the game in each condition (before and after the test), the
// questionnaire, the raffle, the thanks, the withdrawal and an error page.
// Any violation of impact "serious" or "critical" fails the test.
import assert from "node:assert/strict";
import { createRequire } from "node:module";
import { test } from "node:test";

import { ALL_CONDITIONS, BASE_URL, browserForTests, waitForGame, waitForState } from "./helpers.mjs";

const browser = browserForTests();
const AXE = createRequire(import.meta.url).resolve("axe-core/axe.min.js");

/// A participant's context; axe is injected as a script, which the
/// server's Content-Security-Policy would refuse, so this context bypasses it.
function newContext(options = {}) {
  return browser().newContext({ viewport: { width: 1000, height: 1000 }, bypassCSP: true, ...options });
}

/// The serious and critical violations of axe on the page, in words.
async function violations(page) {
  await page.addScriptTag({ path: AXE });
  const found = await page.evaluate(async () => {
    const result = await window.axe.run(document, { resultTypes: ["violations"] });
    // Rules that found nothing wrong: proof that axe looked at the page.
    if (result.passes.length < 10) return [{ id: "axe-did-not-run", impact: "critical", passes: result.passes.length }];
    return result.violations.map((v) => ({
      id: v.id,
      impact: v.impact,
      help: v.help,
      nodes: v.nodes.map((n) => n.target.join(" ")),
    }));
  });
  return found.filter((v) => v.impact === "serious" || v.impact === "critical");
}

const checked = [];

async function check(page, name) {
  const found = await violations(page);
  checked.push(name);
  assert.deepEqual(found, [], `${name} (${page.url()}): ${JSON.stringify(found, null, 1)}`);
}

test("no participant page has a serious or critical accessibility violation", async () => {
  const seen = new Set();
  let survey;
  for (let i = 0; i < 16 && seen.size < ALL_CONDITIONS.length; i++) {
    const context = await newContext();
    const page = await context.newPage();
    await page.goto(BASE_URL + "/");
    if (i === 0) await check(page, "introduction");
    await page.getByRole("link", { name: "Begin" }).click();
    await page.waitForURL("**/consent");
    if (i === 0) await check(page, "consent");
    await page.getByRole("button", { name: "I agree" }).click();
    await page.waitForURL("**/play");
    await waitForGame(page);
    const condition = await page.locator("#game").getAttribute("data-condition");
    if (seen.has(condition)) {
      await context.close();
      continue;
    }
    seen.add(condition);
    await check(page, `play (${condition}, practice)`);
    if (survey) {
      await context.close();
      continue;
    }
    // One session goes on through the test to the questionnaire and after.
    await page.locator("#start-button").click();
    await waitForState(page, (s) => s.stage === "training" && s.step >= 1, "training", 60_000);
    await check(page, `play (${condition}, training)`);
    await page.locator("#ready-button").click();
    await waitForState(page, (s) => s.stage === "finished", "the end of the test", 40_000);
    await page.locator("#to-survey").waitFor({ state: "visible", timeout: 30_000 });
    await check(page, `play (${condition}, score)`);
    survey = { context, page };
  }
  assert.deepEqual([...seen].sort(), [...ALL_CONDITIONS].sort(), "every condition was reached");

  const { context, page } = survey;
  await page.locator("#to-survey").click();
  await page.waitForURL("**/survey");
  await check(page, "questionnaire");
  // A questionnaire sent half answered shows its errors: checked too.
  await page.getByRole("button", { name: "Send my answers" }).click();
  await page.locator("#survey-error").waitFor({ state: "visible", timeout: 30_000 });
  await check(page, "questionnaire with errors");
  const names = await page.locator("fieldset.item input[type=radio]").evaluateAll((inputs) => [
    ...new Set(inputs.map((i) => i.name)),
  ]);
  for (const name of names) await page.locator(`input[name="${name}"][value="5"]`).check();
  await page.getByRole("button", { name: "Send my answers" }).click();
  await page.waitForURL(/\/(raffle|thanks)$/);
  if (page.url().endsWith("/raffle")) {
    await check(page, "raffle");
    await page.locator("#email").fill("axe@example.org");
    await page.getByRole("button", { name: "Enter the raffle" }).click();
    await page.waitForURL("**/thanks");
  }
  await check(page, "thanks");
  await page.goto(BASE_URL + "/withdraw");
  await check(page, "withdraw");
  await context.close();

  const other = await newContext();
  const lost = await other.newPage();
  const response = await lost.goto(BASE_URL + "/no-such-page");
  assert.equal(response.status(), 404);
  await check(lost, "an error page (404)");
  // The check itself finds what it should: an image without a text alternative.
  await lost.evaluate(() => document.querySelector("main").append(document.createElement("img")));
  assert.ok((await violations(lost)).some((v) => v.id === "image-alt"), "axe reports a missing alt");
  await lost.goto(BASE_URL + "/withdraw");
  await check(lost, "withdraw without a session");
  await other.close();
  assert.ok(checked.includes("raffle") || checked.includes("thanks"));
});
