// The caregiver app's scenarios in Debian's chromium, driven by
// playwright-core. Run by caregiver_app_test with a config file naming the
// app's URL, the tokens, the person and the decision to correct; exits
// non-zero at the first failed check, saying which.
'use strict';

const crypto = require('crypto');
const fs = require('fs');
const path = require('path');
const { chromium } = require('playwright-core');

const config = JSON.parse(fs.readFileSync(process.argv[2], 'utf8'));
const timeout = config.timeoutSeconds * 1000;
const TOKEN_KEY = 'taaco.caregiver.token';
const DO_WORDS = {
  ADAPTATION_DO_NOW: 'Do it now',
  ADAPTATION_DO_LATER: 'Do it later',
  ADAPTATION_REMIND: 'Remind the person',
  ADAPTATION_NO_ACTION: 'Leave it alone',
};

function check(condition, what) {
  if (!condition) throw new Error(`check failed: ${what}`);
  console.log(`ok: ${what}`);
}

async function screenshot(page, name) {
  const file = path.join(config.screenshots, `${name}.png`);
  await page.screenshot({ path: file, fullPage: true });
  console.log(`screenshot: ${file}`);
}

// Every control has a name a screen reader reads out.
async function checkLabels(page, where) {
  const unnamed = await page.evaluate(() => {
    const missing = [];
    for (const control of document.querySelectorAll('input, select, button, textarea')) {
      if (control.closest('[hidden]')) continue;
      const named = (control.labels && control.labels.length > 0) ||
        control.getAttribute('aria-label') ||
        (control.tagName === 'BUTTON' && control.textContent.trim());
      if (!named) missing.push(control.outerHTML.slice(0, 80));
    }
    return missing;
  });
  check(unnamed.length === 0, `${where}: every control is labelled ${JSON.stringify(unnamed)}`);
}

async function noHorizontalScroll(page, where) {
  const widths = await page.evaluate(() => ({
    scroll: document.documentElement.scrollWidth,
    client: document.documentElement.clientWidth,
  }));
  check(widths.scroll <= widths.client,
    `${where} at 360 px: no horizontal scrolling (${widths.scroll} <= ${widths.client})`);
}

async function signIn(page, token) {
  await page.getByLabel('Sign-in token', { exact: true }).fill(token);
  await page.getByLabel('Sign-in token', { exact: true }).press('Enter');  // by keyboard
  await page.getByRole('heading', { name: 'What the robot decided' }).waitFor();
}

// The base64 SHA-256 of the server certificate's public key: chromium
// trusts that one key (the test's own CA is not in its store) and no other.
function serverKeyPin() {
  const certificate = new crypto.X509Certificate(fs.readFileSync(config.serverCertificate));
  const spki = certificate.publicKey.export({ type: 'spki', format: 'der' });
  return crypto.createHash('sha256').update(spki).digest('base64');
}

let failurePage = null;  // shown in a screenshot if a check fails

async function main() {
  const browser = await chromium.launch({
    executablePath: '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      `--ignore-certificate-errors-spki-list=${serverKeyPin()}`],
  });
  const context = await browser.newContext({ viewport: { width: 1000, height: 900 } });
  const page = await context.newPage();
  failurePage = page;
  page.setDefaultTimeout(30000);
  const dialogs = [];
  const problems = [];
  page.on('dialog', async (dialog) => { dialogs.push(dialog.message()); await dialog.dismiss(); });
  page.on('pageerror', (error) => problems.push(`page error: ${error.message}`));
  page.on('console', (message) => {
    if (message.type() === 'error' && /Content Security Policy|Refused to/.test(message.text())) {
      problems.push(`console: ${message.text()}`);
    }
  });
  const transferred = {};
  page.on('response', async (response) => {
    const url = new URL(response.url());
    if (url.pathname.startsWith('/api/')) return;
    try { transferred[url.pathname] = (await response.body()).length; } catch (e) { /* redirects */ }
  });

  // The first page: its headers and its weight.
  const first = await page.goto(config.url, { waitUntil: 'networkidle' });
  const headers = first.headers();
  const csp = headers['content-security-policy'] || '';
  console.log(`Content-Security-Policy: ${csp}`);
  check(csp.includes("default-src 'none'") && csp.includes("frame-ancestors 'none'") &&
    !csp.includes('unsafe-inline') && !csp.includes('unsafe-eval'), 'a strict CSP is served');
  check(headers['x-content-type-options'] === 'nosniff', 'X-Content-Type-Options: nosniff');
  check(headers['referrer-policy'] === 'no-referrer', 'Referrer-Policy: no-referrer');
  check((headers['strict-transport-security'] || '').includes('max-age='), 'HSTS over TLS');
  const weight = Object.values(transferred).reduce((sum, bytes) => sum + bytes, 0);
  console.log(`page weight: ${weight} bytes (${JSON.stringify(transferred)})`);
  await checkLabels(page, 'sign-in page');
  await screenshot(page, 'signin');

  // A wrong token is refused in words.
  await page.getByLabel('Sign-in token', { exact: true }).fill('not a token');
  await page.getByRole('button', { name: 'Sign in' }).click();
  check(await page.getByText('This is not a sign-in token').isVisible(), 'a malformed token is refused in words');

  // Sign in: the token lives in sessionStorage only.
  await signIn(page, config.caregiverToken);
  check(!page.url().includes(config.caregiverToken.slice(0, 20)), 'the token is not in the URL');
  check(await page.evaluate((key) => sessionStorage.getItem(key), TOKEN_KEY) === config.caregiverToken,
    'the token is kept in sessionStorage');
  check((await context.cookies()).length === 0 && await page.evaluate(() => document.cookie) === '',
    'no cookie is set');
  check(await page.getByLabel('Person', { exact: true }).inputValue() === config.user, 'the token\'s person is chosen');

  // The robot's decision, in words.
  const card = page.locator(`[data-decision="${config.decisionId}"]`);
  await card.waitFor();
  const cardText = await card.innerText();
  check(cardText.includes('handling the knife') && cardText.includes(config.asleep),
    'the decision shows its task and situation');
  check(/How sure\s*\d+ %/.test(cardText) && cardText.includes('Why') && cardText.includes('version'),
    'the decision says how sure, why and which model');
  await checkLabels(page, 'decisions page');
  await screenshot(page, 'decisions');

  // Correct it: what the person wanted, the fact that mattered, a reason.
  await card.getByRole('button', { name: 'This was wrong: correct it' }).click();
  await card.getByRole('radio', { name: DO_WORDS[config.wanted] }).check();
  await card.getByRole('checkbox', { name: config.asleep }).check();
  await card.getByLabel('About', { exact: true }).selectOption({ label: 'the action: handling the knife' });
  await card.getByLabel('Reason', { exact: true }).fill('is noisy');
  await card.getByRole('button', { name: 'Add this reason' }).click();
  check(await card.getByText('handling the knife is noisy').isVisible(), 'the reason is listed');
  await checkLabels(page, 'correction form');
  await card.getByRole('button', { name: 'Send the correction' }).click();
  await card.getByText('Asked again now, the robot would:').waitFor({ timeout });
  const learned = await card.innerText();
  check(/The robot has learned it: model version \d+/.test(learned), 'the model version went up');
  const again = await card.locator('.answer .what').innerText();
  check(again === DO_WORDS[config.wanted], `the same question is now answered "${again}"`);
  await screenshot(page, 'correction');

  // The correction is among the feedback.
  await page.getByRole('link', { name: 'Feedback' }).click();
  await page.getByRole('heading', { name: 'What the robot was told' }).waitFor();
  await page.locator('[data-feedback]').first().waitFor();
  check(await page.getByText('correction', { exact: true }).count() === 1, 'the correction is listed');
  await screenshot(page, 'feedback');

  // Teaching: an invalid field is named next to its input.
  await page.getByRole('link', { name: 'Teach' }).click();
  await page.getByRole('heading', { name: 'Teach a preference' }).waitFor();
  await page.locator('#teach-levels fieldset').first().waitFor();
  // The robot's own questions about the tasks it knows of for this person.
  await page.locator('#questions-box').waitFor({ state: 'visible', timeout });
  const questions = page.locator('#questions [data-question]');
  const asked = await questions.count();
  check(asked >= 1 && asked <= 3, `the robot would like to know ${asked} things`);
  const firstQuestion = await questions.first().innerText();
  check(/cannot tell whether to/.test(firstQuestion),
    `a question says what the robot is unsure of: "${firstQuestion.replace(/\n+/g, ' / ')}"`);
  await questions.first().getByRole('button', { name: 'Answer this' }).click();
  const filled = await page.locator('#teach-form').getByLabel('Action', { exact: true }).inputValue();
  check(filled.length > 0 && firstQuestion.startsWith(filled), `answering it fills in its task ("${filled}")`);
  await screenshot(page, 'questions');
  await page.locator('#teach-form').getByLabel('Action', { exact: true }).fill('drying the cups');
  await page.locator('#teach-form').getByLabel('Activity', { exact: true }).fill('tidying up');
  await page.locator('#teach-form').getByLabel('Objects', { exact: true }).fill('cup, Cup');
  await page.locator('#teach-form').getByLabel('Places', { exact: true }).fill('kitchen');
  await page.getByRole('button', { name: 'Save this preference' }).click();
  const objectsError = page.locator('#teach-objects-error');
  await objectsError.waitFor({ state: 'visible' });
  const objectsProblem = await objectsError.innerText();
  check(objectsProblem.startsWith('Objects:'), `the invalid field is named at its input: "${objectsProblem}"`);
  check(await page.locator('#teach-form').getByLabel('Objects', { exact: true }).getAttribute('aria-invalid') === 'true', 'the input is marked invalid');
  check(!/INVALID_ARGUMENT|\b400\b/.test(await page.locator('main').innerText()), 'no status code is shown');
  await checkLabels(page, 'teach page');
  await screenshot(page, 'teach');

  // The model page and consent.
  await page.getByRole('link', { name: 'Model' }).click();
  await page.locator('#model-source').waitFor();
  check((await page.locator('#model-source').innerText()).includes('own model'), 'the model page names the model');
  await checkLabels(page, 'model page');

  // Phone-sized screen: no horizontal scrolling on the main pages.
  await page.setViewportSize({ width: 360, height: 780 });
  for (const [hash, heading] of [['#/decisions', 'What the robot decided'], ['#/ask', 'What would the robot do if…'],
    ['#/teach', 'Teach a preference'], ['#/feedback', 'What the robot was told'],
    ['#/model', 'The robot\'s model of this person']]) {
    await page.goto(config.url + hash);
    await page.getByRole('heading', { name: heading }).waitFor();
    await page.waitForLoadState('networkidle');
    await noHorizontalScroll(page, hash);
  }
  await page.goto(`${config.url}#/decisions`);
  await page.locator(`[data-decision="${config.decisionId}"]`).waitFor();
  await screenshot(page, 'decisions-phone');
  await page.setViewportSize({ width: 1000, height: 900 });

  // Sign out clears the token, also after a reload.
  await page.getByRole('button', { name: 'Sign out' }).click();
  await page.getByRole('heading', { name: 'Sign in' }).waitFor();
  check(await page.evaluate((key) => sessionStorage.getItem(key), TOKEN_KEY) === null, 'sign-out clears the token');
  await page.reload();
  check(await page.getByRole('heading', { name: 'Sign in' }).isVisible(), 'after a reload the app asks to sign in');

  // Another person's caregiver sees nothing of this person.
  await signIn(page, config.otherToken);
  const people = await page.getByLabel('Person', { exact: true }).locator('option').allInnerTexts();
  check(people.length === 1 && people[0] === config.other, 'only the token\'s person can be chosen');
  await page.waitForLoadState('networkidle');
  check(await page.locator(`[data-decision="${config.decisionId}"]`).count() === 0,
    'the other person\'s decisions are not shown');
  const forged = await page.evaluate(async ({ user, key }) => {
    const response = await fetch('api/v1/Personalization/ListDecisions', {
      method: 'POST',
      headers: { 'Content-Type': 'application/json', Authorization: `Bearer ${sessionStorage.getItem(key)}` },
      body: JSON.stringify({ userId: user }),
    });
    return { status: response.status, body: await response.text() };
  }, { user: config.user, key: TOKEN_KEY });
  check(forged.status === 403 && !forged.body.includes('handling the knife'),
    `asking for the other person directly is refused (${forged.status})`);
  // The neighbour's feedback names a mug and a reason like markup: shown
  // as their characters, running nothing.
  await page.getByRole('link', { name: 'Feedback' }).click();
  await page.locator('[data-feedback]').first().waitFor();
  const feedbackText = await page.locator('#feedback-list').innerText();
  check(feedbackText.includes(config.hostileConcept) && feedbackText.includes(config.hostileObject),
    'hostile texts are shown as their characters');
  check(await page.locator('#feedback-list img, #feedback-list script, #feedback-list b').count() === 0,
    'hostile texts made no elements');
  await page.getByRole('link', { name: 'Teach' }).click();
  await page.locator('#teach-levels fieldset').first().waitFor();
  await page.locator('#teach-form').getByLabel('Objects', { exact: true }).fill(config.hostileObject);
  await page.locator('#teach-form').getByLabel('About', { exact: true }).focus();
  check(await page.locator('#teach-form img, #teach-form script, #teach-form b').count() === 0,
    'a typed hostile object makes no elements among the reasons');
  const anonymous = await page.evaluate(async () => (await fetch('api/v1/Personalization/ListDecisions', {
    method: 'POST', headers: { 'Content-Type': 'application/json' }, body: '{}' })).status);
  check(anonymous === 401, 'a call without a token is refused');

  check(dialogs.length === 0, `no dialog was opened ${JSON.stringify(dialogs)}`);
  check(problems.length === 0, `no script errors or CSP violations ${JSON.stringify(problems)}`);
  await browser.close();
}

main().catch(async (error) => {
  console.error(error && error.stack ? error.stack : String(error));
  if (failurePage) {
    try {
      console.error(`the page said: ${await failurePage.locator('main').innerText()}`);
      await screenshot(failurePage, 'failure');
    } catch (ignored) { /* the page is gone */ }
  }
  process.exit(1);
});
