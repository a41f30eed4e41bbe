// What the browser flows (flow.mjs, studies.mjs) share: the platform's address and token and the screenshot folder
// from the environment, Chromium, the API as the test sees it, checks, screenshots, downloads, and the run of a
// flow in one browser page.

import { mkdir } from 'node:fs/promises';
import path from 'node:path';
import { chromium } from 'playwright-core';

export const BASE_URL = required('SIMUSER_URL');
export const TOKEN = required('SIMUSER_TOKEN');
const SCREENSHOTS = required('SCREENSHOT_DIR');
const CHROMIUM = process.env.CHROMIUM_PATH ?? '/usr/bin/chromium';
/** Flags for headless software rendering, so that WebGL (Viser's 3D view) works without a GPU. */
const CHROMIUM_ARGS = [
  '--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
  '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
];
/** Evaluations run at this rate: the slowest the API takes, and the quickest to simulate. */
export const RATE_HZ = 20;

/** A panel facing the user with two target sites (5 cm radius) and one site that is not a target. */
export const DEVICE_XML = `<mujoco model="panel">
  <worldbody>
    <body name="panel">
      <geom name="board" type="box" size="0.01 0.2 0.15" rgba="0.8 0.8 0.85 1"/>
      <site name="target_play" pos="-0.02 0.08 0.05" size="0.05" rgba="0.2 0.7 0.3 1"/>
      <site name="target_stop" pos="-0.02 -0.08 -0.05" size="0.05" rgba="0.8 0.2 0.2 1"/>
      <site name="label" pos="-0.02 0 0.12" size="0.01"/>
    </body>
  </worldbody>
</mujoco>
`;

function required(name) {
  const value = process.env[name];
  if (!value) {
    console.error(`flow: set ${name}`);
    process.exit(2);
  }
  return value;
}

export class FlowError extends Error {}

export function check(condition, message) {
  if (!condition) throw new FlowError(message);
}

export function log(message) {
  console.log(message);
}

async function api(method, route, body) {
  const init = { method, headers: { Authorization: `Bearer ${TOKEN}` } };
  if (body instanceof FormData) init.body = body;
  else if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const response = await fetch(`${BASE_URL}/api/v1${route}`, init);
  if (!response.ok) throw new FlowError(`${method} ${route} answered ${response.status}: ${await response.text()}`);
  return response.json();
}

/** The API, as the test sees it (to compare the page with). */
export const apiGet = (route) => api('GET', route);
/** A JSON body, or a FormData (an upload). */
export const apiPost = (route, body) => api('POST', route, body);

export async function screenshot(page, name) {
  const file = path.join(SCREENSHOTS, `${name}.png`);
  // A full-page screenshot resizes the viewport; Chromium then scrolls a focused text field back into view
  // at the next input (as for an on-screen keyboard), which would move the page under the next click.
  const focused = await page.evaluateHandle(() => {
    const element = document.activeElement;
    element?.blur();
    return element;
  });
  await page.screenshot({ path: file, fullPage: true });
  await focused.evaluate((element) => element?.focus({ preventScroll: true }));
  await focused.dispose();
  log(`screenshot: ${file}`);
}

export async function readDownload(download) {
  const chunks = [];
  for await (const chunk of await download.createReadStream()) chunks.push(chunk);
  return Buffer.concat(chunks);
}

/** Close enough for numbers that went through JSON and String() on both sides: equal, in practice. */
export function sameNumber(a, b) {
  return Math.abs(a - b) <= 1e-12 * Math.max(1, Math.abs(a), Math.abs(b));
}

/** Sign in with the flow's token on the sign-in page; done once the jobs list shows. */
export async function signIn(page) {
  await page.goto(BASE_URL);
  await page.getByLabel('API token').fill(TOKEN);
  await page.keyboard.press('Enter');
  await page.getByRole('heading', { name: 'Jobs', level: 1 }).waitFor();
  log('step: signed in');
}

/** The job `jobId` once it has succeeded (by the API), within `timeoutMs`; fails when it ends otherwise. */
export async function waitForJob(jobId, timeoutMs) {
  const deadline = Date.now() + timeoutMs;
  for (;;) {
    const job = await apiGet(`/jobs/${jobId}`);
    if (job.status === 'succeeded') return job;
    check(!['failed', 'cancelled'].includes(job.status), `job ${jobId} ended ${job.status}: ${job.error}`);
    check(Date.now() < deadline, `job ${jobId} did not finish`);
    await new Promise((resolve) => setTimeout(resolve, 500));
  }
}

/**
 * Run `steps(page)` in a fresh Chromium page: "flow: passed" when they pass and the page threw nothing, else
 * "flow: FAILED: ..." with a screenshot of where it stopped, and exit status 1.
 */
export async function runFlow(steps) {
  await mkdir(SCREENSHOTS, { recursive: true });
  const browser = await chromium.launch({ executablePath: CHROMIUM, args: CHROMIUM_ARGS });
  const context = await browser.newContext({ viewport: { width: 1440, height: 900 }, acceptDownloads: true });
  const page = await context.newPage();
  page.setDefaultTimeout(30_000);
  const pageErrors = [];
  page.on('pageerror', (error) => pageErrors.push(error.message));
  if (process.env.FLOW_DEBUG) page.on('console', (message) => log(`console.${message.type()}: ${message.text()}`));
  try {
    await steps(page, () => check(pageErrors.length === 0, `uncaught errors in the page: ${pageErrors.join('; ')}`));
    log('flow: passed');
  } catch (error) {
    await screenshot(page, 'failure').catch(() => {});
    console.error(`flow: FAILED: ${error instanceof FlowError ? error.message : error.stack}`);
    if (pageErrors.length) console.error(`uncaught errors in the page: ${pageErrors.join('; ')}`);
    process.exitCode = 1;
  } finally {
    await browser.close();
  }
}
