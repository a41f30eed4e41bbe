// A design study in Debian's Chromium, against a running platform (API server and worker): sign in, plan a study
// of the shipped user over an uploaded device with a 2-value grid, count its conditions as the grid (and a list of
// conditions) is typed, estimate the episodes from a pilot evaluation, see a plan out of reach refused with the
// API's detail, submit, watch the conditions' progress to the end, read the results against the API's analysis
// (figures, comparison sentences, inline plots), download the report and the trials, and find the study in the list.
//
// Usage: node studies.mjs  with SIMUSER_URL, SIMUSER_TOKEN and SCREENSHOT_DIR set; STUDY_TIMEOUT_S bounds the
// study's run. Prints one line "step: ..." per step and finally "flow: passed"; exits 1 on the first failed step.

import {
  DEVICE_XML,
  RATE_HZ,
  apiGet,
  apiPost,
  check,
  log,
  readDownload,
  runFlow,
  sameNumber,
  screenshot,
  signIn,
  waitForJob,
} from './common.mjs';

/** The study's conditions and the pilot run on a busy 2-core machine. */
const STUDY_TIMEOUT_MS = Number(process.env.STUDY_TIMEOUT_S ?? 600) * 1000;
/** The API checks every condition (compiles its scene) before it answers. */
const SUBMIT_TIMEOUT_MS = 180_000;
const EPISODES = 2;
const TARGETS_PER_EPISODE = 3;
const FORWARD_VALUES = [0.45, 0.55];
/** Up from the shoulder, where the panel's nearest point is out of the arm's reach. */
const OUT_OF_REACH_UP_M = 1.2;
const DIFFERENCE_MS = 50;
const ENDED = ['succeeded', 'failed', 'cancelled'];

/** The device and a pilot evaluation (3 episodes: the power estimate's SD needs them), through the API. */
async function prepare() {
  const upload = new FormData();
  upload.append('file', new Blob([DEVICE_XML], { type: 'text/xml' }), 'panel.xml');
  const device = await apiPost('/devices', upload);
  const pilot = await apiPost('/jobs', {
    kind: 'evaluate',
    task: { user: 'shipped:pointing', episodes: 3, rate_hz: RATE_HZ, task_params: { targets_per_episode: TARGETS_PER_EPISODE } },
  });
  log(`step: device ${device.id} uploaded and pilot evaluation ${pilot.id} submitted through the API`);
  return { device, pilot };
}

async function emptyList(page) {
  await page.getByRole('link', { name: 'Studies', exact: true }).click();
  await page.getByRole('heading', { name: 'Studies', level: 1 }).waitFor();
  await page.getByText('No studies yet.').waitFor();
  check((await page.locator('#nav a[aria-current="page"]').textContent()) === 'Studies', 'the nav does not mark Studies');
  await screenshot(page, '11-studies-empty');
  log('step: the studies page lists none yet');
}

/** The live count of conditions, as the form shows it (data-conditions), once it reads `expected`. */
async function expectCount(page, expected) {
  const count = page.locator('[data-testid="condition-count"]');
  await page.waitForFunction(([node, value]) => node.dataset.conditions === value, [await count.elementHandle(), String(expected)]);
  return count.textContent();
}

async function planStudy(page, device, pilot) {
  await page.getByRole('link', { name: 'New study' }).click();
  await page.getByRole('heading', { name: 'New study' }).waitFor();
  const form = page.locator('form.study-form');
  await form.waitFor();
  check((await page.getByLabel('Trained user', { exact: true }).inputValue()) === 'shipped:pointing', 'shipped:pointing is not offered first');
  check((await page.getByLabel('Device', { exact: true }).inputValue()) === device.id, 'the uploaded device is not chosen');
  check(!(await page.getByLabel('Trained user', { exact: true }).locator('option[value="shipped:tracking"]').count()),
    'the tracking user, whose task takes no device, is offered for a study');
  await page.getByLabel('Name', { exact: true }).fill('panel placement');
  await page.getByLabel('Episodes of each condition').fill(String(EPISODES));
  await page.getByLabel('Control rate (Hz)').fill(String(RATE_HZ));
  await page.getByLabel('Targets per episode').fill(String(TARGETS_PER_EPISODE));

  // The count follows the grid as it is typed: 2 values, then 2 × 2, a value that is no number, then 2 again.
  const forward = page.getByLabel('Forward (m): values', { exact: true });
  const up = page.getByLabel('Up (m): values', { exact: true });
  await forward.fill(FORWARD_VALUES.join(', '));
  const two = await expectCount(page, 2);
  check(two.includes(`${2 * EPISODES} episodes in all`), `the count reads ${two}`);
  await up.fill('0, 0.1');
  await expectCount(page, 4);
  await up.fill('0, high');
  await expectCount(page, '');
  await up.fill('');
  await expectCount(page, 2);
  log(`step: the grid's count of conditions follows the typing: ${two}`);

  // Listed conditions instead: rows added and removed are counted, and two of one name are refused here.
  await page.getByLabel('Listed conditions', { exact: false }).check();
  await expectCount(page, 2);
  await page.getByRole('button', { name: 'Add a condition' }).click();
  await expectCount(page, 3);
  await page.getByRole('button', { name: 'Remove this condition' }).last().click();
  await expectCount(page, 2);
  await page.getByLabel('Condition 2: name').fill('condition 1');
  await page.getByRole('button', { name: 'Start the study' }).click();
  await page.getByText('name: another condition is named condition 1').waitFor();
  check((await page.getByLabel('Condition 2: name').getAttribute('aria-invalid')) === 'true', 'the repeated name is not marked invalid');
  await page.getByLabel('A grid', { exact: false }).check();
  await expectCount(page, 2);
  log('step: listed conditions are counted as rows come and go, and a repeated name is refused in the form');

  // The power estimate from the pilot, as the API gives it.
  await page.getByLabel('Pilot evaluation').selectOption(pilot.id);
  await page.getByLabel('Difference to detect (ms)').fill(String(DIFFERENCE_MS));
  await page.getByRole('button', { name: 'Estimate the episodes' }).click();
  const sentence = page.locator('[data-testid="power"] .sentence');
  await sentence.waitFor({ timeout: 120_000 });
  const estimate = await apiGet(`/studies/power?pilot=${pilot.id}&difference_ms=${DIFFERENCE_MS}`);
  check((await sentence.textContent()) === estimate.sentence, `the estimate reads ${await sentence.textContent()}, the API says ${estimate.sentence}`);
  check((await sentence.getAttribute('data-episodes')) === String(estimate.episodes), 'the estimate shows other episodes');
  await screenshot(page, '12-new-study');
  log(`step: power estimate shown: ${estimate.sentence}`);

  // Out of the arm's reach: the client lets it through (it is within the bounds), the API refuses it.
  const baseUp = page.getByLabel('up (z)', { exact: true });
  const upDefault = await baseUp.inputValue();
  await baseUp.fill(String(OUT_OF_REACH_UP_M));
  const [refusal] = await Promise.all([
    page.waitForResponse((response) => response.url().endsWith('/api/v1/studies') && response.request().method() === 'POST', { timeout: SUBMIT_TIMEOUT_MS }),
    page.getByRole('button', { name: 'Start the study' }).click(),
  ]);
  check(refusal.status() === 422, `the plan out of reach was answered ${refusal.status()}`);
  const { detail } = await refusal.json();
  check(typeof detail === 'string' && /^conditions\[0\] \('forward=0.45'\): device .* is out of reach/.test(detail), `the API refused it with ${JSON.stringify(detail)}`);
  const formError = page.locator('[data-testid="form-error"]');
  await formError.waitFor();
  check((await formError.textContent()) === `The API did not take the study: ${detail}`, `the form says ${await formError.textContent()}`);
  check((await apiGet('/studies')).length === 0, 'the refused study was stored');
  await screenshot(page, '13-new-study-refused');
  log(`step: a plan out of reach refused, the API's detail shown: ${detail}`);

  await baseUp.fill(upDefault);
  await page.getByRole('button', { name: 'Start the study' }).click();
  await page.waitForURL(/#\/studies\/[0-9a-f-]{36}$/, { timeout: SUBMIT_TIMEOUT_MS });
  const studyId = page.url().split('/').pop();
  const study = await apiGet(`/studies/${studyId}`);
  check(study.name === 'panel placement', `submitted as ${study.name}`);
  check(JSON.stringify(study.conditions.map((condition) => condition.parameters['device.position_m.forward'])) === JSON.stringify(FORWARD_VALUES),
    `conditions ${JSON.stringify(study.conditions.map((condition) => condition.parameters))}`);
  for (const { job } of study.conditions) {
    const { config } = job;
    check(config.episodes === EPISODES && config.rate_hz === RATE_HZ, `a condition runs ${JSON.stringify(config)}`);
    check(config.task_params.targets_per_episode === TARGETS_PER_EPISODE && config.device.id === device.id, `a condition runs ${JSON.stringify(config)}`);
    check(JSON.stringify(config.device.position_m.slice(1)) === JSON.stringify([-0.1, Number(upDefault)]), `a condition is placed at ${config.device.position_m}`);
  }
  log(`step: study ${studyId} submitted from the form: ${study.conditions.map((condition) => condition.name).join(', ')}`);
  return study;
}

async function watchStudy(page, study) {
  const status = page.locator('.status-row [data-status]').first();
  await status.waitFor();
  check(await page.getByRole('button', { name: 'Cancel study' }).isVisible(), 'no Cancel button while the study runs');
  const seen = new Set();
  let screenshotTaken = false;
  const deadline = Date.now() + STUDY_TIMEOUT_MS;
  for (;;) {
    const state = await status.getAttribute('data-status');
    const rows = await page.locator('table.conditions tbody tr').evaluateAll((nodes) =>
      nodes.map((node) => `${node.dataset.condition}=${node.dataset.status}:${node.querySelector('progress')?.dataset.percent}`));
    seen.add(`${state} [${rows.join(' ')}]`);
    if (!screenshotTaken && rows.some((row) => row.includes('=running:') && !row.endsWith(':'))) {
      await screenshot(page, '14-study-running');
      screenshotTaken = true;
    }
    if (ENDED.includes(state)) {
      check(state === 'succeeded', `the study ended ${state}: ${await page.locator('[data-testid="study-error"]').textContent().catch(() => '')}`);
      break;
    }
    check(Date.now() < deadline, `the study did not end in ${STUDY_TIMEOUT_MS / 1000} s; seen ${[...seen].join(', ')}`);
    await page.waitForTimeout(500);
  }
  const percents = await page.locator('table.conditions progress').evaluateAll((nodes) => nodes.map((node) => node.dataset.percent));
  check(percents.length === study.conditions.length && percents.every((percent) => percent === '100'), `the conditions end at ${percents}`);
  check(!(await page.getByRole('button', { name: 'Cancel study' }).count()), 'the Cancel button outlived the study');
  if (!screenshotTaken) log('step: no condition was seen running between two looks (they ran quickly)');
  log(`step: the conditions' progress reached 100 % without a reload; seen ${[...seen].join(', ')}`);
}

async function checkResults(page, study) {
  const analysis = await apiGet(`/studies/${study.id}/results/analysis`);
  await page.locator('table.comparisons').waitFor();
  // Each condition's trial time, as the analysis has it.
  for (const [name, figures] of Object.entries(analysis.conditions)) {
    const cell = page.locator(`table.study-figures tr[data-condition="${name}"] td[data-metric="trial_time_s"]`);
    const shown = Number(await cell.getAttribute('data-value'));
    check(sameNumber(shown, figures.metrics.trial_time_s.mean), `${name}: trial time ${shown}, the analysis ${figures.metrics.trial_time_s.mean}`);
  }
  // Each comparison's trial-time sentence, as the analysis writes it.
  check(analysis.comparisons.length === 1, `${analysis.comparisons.length} comparisons of two conditions`);
  const sentences = await page.locator('ul.sentences li').allTextContents();
  for (const comparison of analysis.comparisons) {
    const expected = comparison.metrics.trial_time_s.sentence;
    check(sentences.includes(expected), `the page says ${JSON.stringify(sentences)}, the analysis ${expected}`);
    const row = page.locator(`table.comparisons tbody[data-a="${comparison.a}"][data-b="${comparison.b}"] tr[data-metric="trial_time_s"]`);
    const difference = comparison.metrics.trial_time_s.difference;
    const shown = await row.locator('td[data-value]').getAttribute('data-value');
    check(difference === null ? shown === '' : sameNumber(Number(shown), difference), `difference ${shown}, the analysis ${difference}`);
  }
  log(`step: figures and comparison match the analysis: ${analysis.comparisons[0].metrics.trial_time_s.sentence}`);

  // The plots, inlined as SVG.
  const plots = study.results.filter((name) => name.startsWith('plots/'));
  check(plots.length >= 2, `the study has the plots ${plots}`);
  for (const name of plots) await page.locator(`figure[data-plot="${name.slice('plots/'.length)}"] svg`).first().waitFor();
  const drawn = await page.locator('figure[data-plot] .plot-image > svg').count();
  check(drawn === plots.length, `${drawn} plots drawn of ${plots.length}`);
  log(`step: ${drawn} plots inlined as SVG (${plots.join(', ')})`);
  await page.waitForTimeout(500);
  await screenshot(page, '15-study-results');
  return analysis;
}

/** Text as Python's html.escape writes it into the report. */
function escapeHtml(text) {
  const entities = { '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#x27;' };
  return text.replace(/[&<>"']/g, (character) => entities[character]);
}

async function downloadFiles(page, study, analysis) {
  const [pdf] = await Promise.all([page.waitForEvent('download'), page.locator('[data-download="report.pdf"]').click()]);
  const pdfBytes = await readDownload(pdf);
  check(pdfBytes.subarray(0, 4).toString() === '%PDF', `the PDF starts with ${JSON.stringify(pdfBytes.subarray(0, 8).toString())}`);
  check(pdf.suggestedFilename() === `simuser-study-${study.id.slice(0, 8)}-report.pdf`, `the report saved as ${pdf.suggestedFilename()}`);
  log(`step: downloaded ${pdf.suggestedFilename()} (${pdfBytes.length} bytes, starts with %PDF)`);
  const [html] = await Promise.all([page.waitForEvent('download'), page.locator('[data-download="report.html"]').click()]);
  const sentence = analysis.comparisons[0].metrics.trial_time_s.sentence;
  check((await readDownload(html)).toString().includes(escapeHtml(sentence)), `the HTML report does not say ${sentence}`);
  const [csv] = await Promise.all([page.waitForEvent('download'), page.locator('[data-download="trials.csv"]').click()]);
  const rows = (await readDownload(csv)).toString().trim().split('\n');
  check(rows[0].split(',').includes('condition'), `trials.csv starts with ${rows[0]}`);
  check(rows.length - 1 === study.conditions.length * EPISODES * TARGETS_PER_EPISODE, `trials.csv has ${rows.length - 1} trials`);
  log(`step: downloaded ${html.suggestedFilename()} and ${csv.suggestedFilename()} (${rows.length - 1} trials)`);
}

async function listed(page, study) {
  await page.getByRole('link', { name: 'Studies', exact: true }).click();
  const row = page.locator(`tr[data-study-id="${study.id}"]`);
  await row.waitFor();
  check((await row.getAttribute('data-status')) === 'succeeded', `the study is listed as ${await row.getAttribute('data-status')}`);
  const counts = await row.locator('[data-testid="condition-counts"]').textContent();
  check(counts === '2 conditions: 2 succeeded', `the list counts ${counts}`);
  await screenshot(page, '16-studies');
  log(`step: the studies list shows it: ${counts}`);
}

await runFlow(async (page, checkPageErrors) => {
  await signIn(page);
  const { device, pilot } = await prepare();
  await emptyList(page);
  await waitForJob(pilot.id, STUDY_TIMEOUT_MS);
  const study = await planStudy(page, device, pilot);
  await watchStudy(page, study);
  const done = await apiGet(`/studies/${study.id}`);
  const analysis = await checkResults(page, done);
  await downloadFiles(page, done, analysis);
  await listed(page, done);
  checkPageErrors();
});
