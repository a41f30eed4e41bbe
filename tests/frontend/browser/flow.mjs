// The whole web UI flow in Debian's Chromium, against a running platform (API server and worker):
// sign in, upload a device (and see a bad one refused), evaluate the shipped user on it, watch the
// progress, read the results against the API's summary, sort the trials, download the report, open
// the replay and wait for its scene, compare two evaluations, delete the device, sign out.
//
// Usage: node flow.mjs  with SIMUSER_URL, SIMUSER_TOKEN and SCREENSHOT_DIR set. Prints one line
// "step: ..." per step, "replay_first_frame_ms: N" and finally "flow: passed"; exits 1 on the first
// failed step.

import { decode } from '@msgpack/msgpack';
import { decompress } from 'fzstd';

import {
  BASE_URL,
  DEVICE_XML,
  FlowError,
  RATE_HZ,
  TOKEN,
  apiGet,
  apiPost,
  check,
  log,
  readDownload,
  runFlow,
  sameNumber,
  screenshot,
  waitForJob,
} from './common.mjs';

/** The evaluation runs on a busy 2-core machine. */
const EVALUATION_TIMEOUT_MS = Number(process.env.EVALUATION_TIMEOUT_S ?? 420) * 1000;
const REPLAY_TIMEOUT_MS = 90_000;
/** Viser messages that draw the model: the first of them is the scene arriving. */
const MODEL_MESSAGES = new Set(['BatchedGlbMessage', 'GlbMessage']);
const EPISODES = 2;

/** Well-formed XML that MuJoCo does not compile: a box needs three half-sizes. */
const BROKEN_XML = `<mujoco model="broken">
  <worldbody><body name="panel"><geom name="plate" type="box" size="0.05 0.05"/></body></worldbody>
</mujoco>
`;

/**
 * The messages of one frame of Viser's websocket, as its client reads them: two little-endian 64-bit sizes
 * (uncompressed, compressed), then zstd-compressed msgpack {messages: [...]}, then binary buffers.
 */
function viserMessages(payload) {
  if (typeof payload === 'string' || payload.length < 16) return [];
  const compressedSize = Number(payload.readBigUInt64LE(8));
  const packed = decompress(new Uint8Array(payload.subarray(16, 16 + compressedSize)));
  return decode(packed).messages ?? [];
}

async function signIn(page) {
  await page.goto(BASE_URL);
  await page.getByRole('heading', { name: 'Sign in' }).waitFor();
  // Keyboard only: the token field has the focus, Enter submits.
  await page.keyboard.type('not-a-token');
  await page.keyboard.press('Enter');
  await page.getByText('This token is not valid').waitFor();
  await screenshot(page, '01-sign-in');
  await page.getByLabel('API token').fill(TOKEN);
  await page.keyboard.press('Enter');
  await page.getByRole('heading', { name: 'Jobs', level: 1 }).waitFor();
  const stored = await page.evaluate(() => sessionStorage.getItem('simuser.token'));
  check(stored === TOKEN, 'the token is not kept in sessionStorage');
  const me = await apiGet('/me');
  await page.locator('#account-name', { hasText: me.name }).waitFor();
  log(`step: signed in as ${me.name}`);
}

async function uploadDevices(page) {
  await page.getByRole('link', { name: 'Devices' }).click();
  await page.getByRole('heading', { name: 'Devices', level: 1 }).waitFor();
  // A bad file through the file picker: the API's detail shows next to the upload.
  await page.locator('#device-file').setInputFiles({ name: 'broken.xml', mimeType: 'text/xml', buffer: Buffer.from(BROKEN_XML) });
  const uploadError = page.locator('[data-testid="upload-error"]');
  await uploadError.waitFor({ state: 'visible', timeout: 120_000 });
  const errorText = await uploadError.textContent();
  check(/does not compile/.test(errorText) && errorText.includes('broken.xml'), `unexpected upload error: ${errorText}`);
  log(`step: bad device refused: ${errorText}`);
  check((await apiGet('/devices')).length === 0, 'the refused device was stored');

  // The good one by drag and drop; the progress bar shows while it goes up.
  const transfer = await page.evaluateHandle((xml) => {
    const data = new DataTransfer();
    data.items.add(new File([xml], 'panel.xml', { type: 'text/xml' }));
    return data;
  }, DEVICE_XML);
  await page.dispatchEvent('.drop-zone', 'dragover', { dataTransfer: transfer });
  await page.dispatchEvent('.drop-zone', 'drop', { dataTransfer: transfer });
  const card = page.locator('li.device', { hasText: 'panel' });
  await card.waitFor({ timeout: 120_000 });
  check(!(await uploadError.isVisible()), 'the error of the bad upload is still shown after a good one');
  await card.locator('.preview img').waitFor({ timeout: 30_000 }).catch(() => {});
  const devices = await apiGet('/devices');
  check(devices.length === 1 && devices[0].name === 'panel', `devices after the upload: ${JSON.stringify(devices)}`);
  const sites = await card.locator('dd').filter({ hasText: 'target_play' }).textContent();
  check(sites.includes('target_stop') && sites.includes('label'), `the card lists the sites as ${sites}`);
  await screenshot(page, '02-devices');
  log(`step: device uploaded by drag and drop: ${devices[0].id}`);
  return devices[0];
}

async function startEvaluation(page, device) {
  await page.locator('li.device', { hasText: 'panel' }).getByRole('button', { name: 'Evaluate on this device' }).click();
  await page.getByRole('heading', { name: 'New job' }).waitFor();
  const form = page.locator('form.job-form');
  await form.waitFor();
  check((await page.getByLabel('Device', { exact: true }).inputValue()) === device.id, 'the device is not preselected');
  check((await page.getByLabel('Task', { exact: true }).inputValue()) === 'device', "the task is not the device's target sites");
  // On a device its look matters: the shipped user that sees is preselected, and the list says who sees.
  check((await page.getByLabel('Trained user', { exact: true }).inputValue()) === 'shipped:pointing_vision', 'the pointing user that sees is not preselected on a device');
  const seeing = await page.getByLabel('Trained user', { exact: true }).locator('option[value="shipped:pointing_vision"]').textContent();
  const reading = await page.getByLabel('Trained user', { exact: true }).locator('option[value="shipped:pointing"]').textContent();
  check(seeing.includes('sees its target') && reading.includes('reads the target’s coordinates'), `the users do not say how they perceive: ${seeing} / ${reading}`);
  check(await page.getByLabel('target_play').isChecked(), 'target_play is not ticked');
  check(!(await page.getByLabel('label', { exact: true }).isChecked()), 'the site "label" is ticked');

  // The form is built from the tasks' declarations: a field per job parameter of pointing with its schema's
  // bounds, starting at the value the chosen user was trained with (else the schema's default), and the device
  // where the task puts it by default.
  const pointing = (await apiGet('/tasks')).tasks.find((task) => task.name === 'pointing');
  const parameters = Object.entries(pointing.job_parameters.properties);
  const trained = (await apiGet('/trained-users')).find((user) => user.id === 'shipped:pointing_vision').config.task_params ?? {};
  const params = form.locator('[data-testid="task-params"]');
  check((await params.locator('input').count()) === parameters.length, `the form has ${await params.locator('input').count()} task parameters, pointing ${parameters.length}`);
  for (const [name, schema] of parameters) {
    const input = params.locator(`input[name="${name}"]`);
    check(await input.isVisible(), `no field for ${name}`);
    const shown = { value: Number(await input.inputValue()), min: Number(await input.getAttribute('min')), max: Number(await input.getAttribute('max')) };
    const declared = { value: trained[name] ?? schema.default, min: schema.minimum ?? schema.exclusiveMinimum, max: schema.maximum };
    check(JSON.stringify(shown) === JSON.stringify(declared), `${name}: the form shows ${JSON.stringify(shown)}, the user and the task declare ${JSON.stringify(declared)}`);
  }
  const position = await Promise.all(['forward (x)', 'left (y)', 'up (z)'].map(async (axis) => Number(await page.getByLabel(axis).inputValue())));
  check(JSON.stringify(position) === JSON.stringify(pointing.parameters.properties.device_position_m.default), `the device is placed at ${position} by default`);
  log(`step: the form shows pointing's ${parameters.length} job parameters with the user's trained values and their bounds`);

  // A user of another task is evaluated on its own task: no pointing targets, no device.
  await page.getByLabel('Trained user', { exact: true }).selectOption('shipped:tracking');
  check(!(await page.getByLabel('Task', { exact: true }).isVisible()), 'the pointing targets are offered for the tracking user');
  check(!(await page.getByLabel('Device', { exact: true }).isVisible()), 'a device is offered for the tracking user');
  check(!(await params.isVisible()), "pointing's task parameters are offered for the tracking user");
  await page.getByLabel('Trained user', { exact: true }).selectOption('shipped:pointing');
  check(await page.getByLabel('Device', { exact: true }).isVisible(), 'the device is not offered again for the pointing user');
  check((await page.getByLabel('Task', { exact: true }).inputValue()) === 'device', "the task is not the device's target sites again");

  // Client-side validation, as the API's: too many episodes, a position out of reach, no dwell time.
  await page.getByLabel('Episodes', { exact: true }).fill('1001');
  await page.getByLabel('forward (x)').fill('2.5');
  await page.getByLabel('Dwell time (s)').fill('0');
  await page.getByRole('button', { name: 'Start the evaluation' }).click();
  await page.getByText('must be from 1 to 1,000').waitFor();
  await page.getByText('each must be from -2 to 2 m').waitFor();
  await page.getByText('must be more than 0 and at most 10').waitFor();
  check((await page.getByLabel('Episodes', { exact: true }).getAttribute('aria-invalid')) === 'true', 'the bad field is not marked invalid');
  await screenshot(page, '03-new-job-invalid');

  await page.getByLabel('Episodes', { exact: true }).fill(String(EPISODES));
  await page.getByLabel('forward (x)').fill(String(position[0]));
  await page.getByLabel('Dwell time (s)').fill(String(pointing.job_parameters.properties.dwell_time_s.default));
  await page.getByLabel('Control rate (Hz)').fill(String(RATE_HZ));
  await screenshot(page, '04-new-job');
  await page.getByRole('button', { name: 'Start the evaluation' }).click();
  await page.waitForURL(/#\/jobs\/[0-9a-f-]{36}$/);
  const jobId = page.url().split('/').pop();
  const job = await apiGet(`/jobs/${jobId}`);
  check(job.kind === 'evaluate' && job.config.user === 'shipped:pointing', `submitted ${JSON.stringify(job.config)}`);
  check(job.config.episodes === EPISODES && job.config.rate_hz === RATE_HZ, `submitted ${JSON.stringify(job.config)}`);
  check(job.config.device?.id === device.id && job.config.variant === 'device', `submitted ${JSON.stringify(job.config)}`);
  check(job.config.device.target_sites === null, 'the default target sites were not sent as null');
  check(Object.keys(job.config.task_params).length === 0, `unchanged task parameters were sent: ${JSON.stringify(job.config.task_params)}`);
  log(`step: evaluation ${jobId} submitted from the form`);
  return jobId;
}

async function watchProgress(page, jobId) {
  const bar = page.locator('.status-row progress');
  await bar.waitFor();
  const seen = new Set();
  let screenshotTaken = false;
  const deadline = Date.now() + EVALUATION_TIMEOUT_MS;
  for (;;) {
    const status = await page.locator('.status-row [data-status]').getAttribute('data-status');
    const percent = await bar.getAttribute('data-percent');
    seen.add(`${status}:${percent}`);
    if (status === 'running' && !screenshotTaken) {
      await screenshot(page, '05-job-running');
      screenshotTaken = true;
    }
    if (status === 'succeeded' && percent === '100') break;
    if (['failed', 'cancelled'].includes(status)) {
      const error = await page.locator('[data-testid="job-error"]').textContent().catch(() => '');
      throw new FlowError(`the evaluation ended ${status}: ${error}`);
    }
    check(Date.now() < deadline, `the evaluation did not finish in ${EVALUATION_TIMEOUT_MS / 1000} s; seen ${[...seen]}`);
    await page.waitForTimeout(250);
  }
  check((await bar.evaluate((node) => node.value)) === 100, 'the progress bar is not full');
  log(`step: progress reached 100 % without a reload; seen ${[...seen].join(', ')}`);
}

async function checkResults(page, jobId) {
  const summary = await apiGet(`/jobs/${jobId}/summary`);
  await page.locator('[data-figure="success_rate"]').waitFor();
  const expected = {
    success_rate: summary.success_rate,
    mean_movement_time_s: summary.mean_movement_time_s,
    mean_trial_time_s: summary.mean_trial_time_s,
    fitts_a_s: summary.fitts?.a_s,
    fitts_b_s_per_bit: summary.fitts?.b_s_per_bit,
    fitts_r_squared: summary.fitts?.r_squared,
    fitts_between_targets_r_squared: summary.fitts_between_targets?.r_squared,
    throughput: summary.throughput?.throughput_bits_per_s,
    trials: summary.trials,
  };
  for (const [figure, value] of Object.entries(expected)) {
    const shown = await page.locator(`[data-figure="${figure}"]`).getAttribute('data-value');
    if (Number.isFinite(value)) {
      check(sameNumber(Number(shown), value), `${figure}: the page shows ${shown}, the summary says ${value}`);
    } else {
      check(shown === '', `${figure}: the page shows ${shown}, the summary has none`);
    }
  }
  const successText = await page.locator('[data-figure="success_rate"]').textContent();
  check(successText === `${(summary.success_rate * 100).toFixed(1)} %`, `success rate shown as ${successText}`);
  log(`step: headline figures match the summary: ${JSON.stringify(expected)}`);

  // Every plot either shows or says why it is missing.
  for (const name of ['fitts', 'movement_time', 'projected_by_width', 'min_jerk']) {
    const plot = page.locator(`figure[data-plot="${name}"]`);
    await plot.locator('img, .muted').first().waitFor();
  }
  const drawn = await page.locator('figure[data-plot] img').count();
  log(`step: ${drawn} of 4 plots drawn`);

  // The trials table: as many rows as the summary's trials, sortable both ways.
  const rows = page.locator('table.trials tbody tr');
  await rows.first().waitFor();
  check((await rows.count()) === summary.trials, `the table has ${await rows.count()} rows, the summary ${summary.trials} trials`);
  const header = page.locator('table.trials th[data-column="trial_time_s"]');
  const column = await page.locator('table.trials th').evaluateAll((nodes) => nodes.findIndex((node) => node.dataset.column === 'trial_time_s'));
  const values = async () => page.locator(`table.trials tbody tr td:nth-child(${column + 1})`).allTextContents().then((texts) => texts.map(Number));
  await header.getByRole('button').click();
  check((await header.getAttribute('aria-sort')) === 'ascending', 'aria-sort is not ascending');
  const ascending = await values();
  check(ascending.every((value, i) => i === 0 || ascending[i - 1] <= value), `not ascending: ${ascending}`);
  await header.getByRole('button').press('Enter');
  const descending = await values();
  check(descending.every((value, i) => i === 0 || descending[i - 1] >= value), `not descending: ${descending}`);
  log('step: trials table sorts by trial time both ways');
  await screenshot(page, '06-results');
  return summary;
}

async function downloadFiles(page, jobId) {
  const [pdf] = await Promise.all([page.waitForEvent('download'), page.locator('[data-download="report.pdf"]').click()]);
  const pdfBytes = await readDownload(pdf);
  check(pdfBytes.subarray(0, 4).toString() === '%PDF', `the PDF starts with ${JSON.stringify(pdfBytes.subarray(0, 8).toString())}`);
  log(`step: downloaded ${pdf.suggestedFilename()} (${pdfBytes.length} bytes, starts with %PDF)`);
  const [csv] = await Promise.all([page.waitForEvent('download'), page.locator('[data-download="trials.csv"]').click()]);
  const header = (await readDownload(csv)).toString().split('\n')[0];
  check(header.startsWith('episode,trial,'), `trials.csv starts with ${header}`);
  check(csv.suggestedFilename().includes(jobId.slice(0, 8)), `trials.csv saved as ${csv.suggestedFilename()}`);
  log(`step: downloaded ${csv.suggestedFilename()}`);
}

async function openReplay(page) {
  let clickedAt = null;
  let firstFrameAt = null;
  let sceneAt = null;
  let socketUrl = null;
  const types = new Set();
  const decodeErrors = [];
  page.on('websocket', (socket) => {
    if (!socket.url().includes('/replay/')) return;
    socketUrl = socket.url();
    socket.on('framereceived', ({ payload }) => {
      if (clickedAt === null) return;
      firstFrameAt ??= Date.now();
      try {
        for (const message of viserMessages(payload)) {
          types.add(message.type);
          if (sceneAt === null && MODEL_MESSAGES.has(message.type)) sceneAt = Date.now();
        }
      } catch (error) {
        decodeErrors.push(error.message);
      }
    });
  });
  const button = page.locator('[data-action="replay"]');
  clickedAt = Date.now();
  await button.click();
  const deadline = Date.now() + REPLAY_TIMEOUT_MS;
  const replayError = page.locator('[data-testid="replay-error"]');
  while (sceneAt === null) {
    if (await replayError.isVisible()) {
      await screenshot(page, '07-replay');
      throw new FlowError(`the replay did not start: ${await replayError.textContent()}`);
    }
    check(Date.now() < deadline,
      `no model from the replay's websocket within ${REPLAY_TIMEOUT_MS / 1000} s (socket: ${socketUrl}; ` +
      `messages: ${[...types].join(', ') || 'none'}; undecodable frames: ${decodeErrors.slice(0, 3).join('; ') || 'none'})`);
    await page.waitForTimeout(50);
  }
  log(`replay_first_frame_ms: ${sceneAt - clickedAt}`);
  log(`replay_first_websocket_frame_ms: ${firstFrameAt - clickedAt}`);
  // The viewer draws into a WebGL canvas (software rendered here); give it a moment before the screenshot.
  const viewer = page.frames().find((frame) => frame.url().includes('/replay/'));
  check(viewer, 'the replay is not shown in the page');
  await viewer.waitForFunction(() => [...document.querySelectorAll('canvas')].some((node) => node.width > 0 && node.height > 0), null, { timeout: 30_000 });
  await page.waitForTimeout(3000);
  await screenshot(page, '07-replay');
  log(`step: replay scene (${[...types].filter((type) => MODEL_MESSAGES.has(type)).join(', ')}) arrived over ${socketUrl}`);
  return sceneAt - clickedAt;
}

async function compare(page, firstId, secondId) {
  const [first, second] = await Promise.all([apiGet(`/jobs/${firstId}/summary`), apiGet(`/jobs/${secondId}/summary`)]);
  await page.goto(`${BASE_URL}/#/compare?a=${firstId}&b=${secondId}`);
  await page.getByRole('heading', { name: 'Compare two evaluations' }).waitFor();
  const row = page.locator('table.compare tr[data-figure="success_rate"]');
  await row.waitFor();
  const shown = await row.locator('td').evaluateAll((cells) => cells.slice(0, 2).map((cell) => cell.dataset.value));
  check(sameNumber(Number(shown[0]), first.success_rate) && sameNumber(Number(shown[1]), second.success_rate),
    `compare shows success rates ${shown}, the summaries ${first.success_rate} and ${second.success_rate}`);
  await page.locator('figure[data-plot="fitts"]').nth(1).waitFor();
  check((await page.locator('figure[data-plot="fitts"]').count()) === 2, 'the two Fitts plots are not side by side');
  await page.waitForTimeout(500);
  await screenshot(page, '09-compare');
  log('step: comparison shows both evaluations');
}

async function jobsList(page, jobIds) {
  await page.getByRole('link', { name: 'Jobs', exact: true }).click();
  await page.getByRole('heading', { name: 'Jobs', level: 1 }).waitFor();
  for (const jobId of jobIds) {
    const row = page.locator(`tr[data-job-id="${jobId}"]`);
    await row.waitFor();
    check((await row.getAttribute('data-status')) === 'succeeded', `job ${jobId} is listed as ${await row.getAttribute('data-status')}`);
    check((await row.locator('progress').getAttribute('data-percent')) === '100', `job ${jobId} is not at 100 % in the list`);
  }
  await screenshot(page, '08-jobs');
  log('step: jobs list shows the evaluations succeeded');
}

/** A training from the form, fine-tuning the shipped user on the ISO circle; cancelled while it waits. */
async function startAndCancelTraining(page) {
  await page.getByRole('link', { name: 'New job' }).click();
  await page.locator('form.job-form').waitFor();
  await page.getByLabel('Train a new user').check();
  check(await page.getByLabel('Trained user', { exact: true }).isHidden(), 'the evaluated user is asked for a training');
  await page.getByLabel('Start from').selectOption('shipped:pointing');
  await page.getByLabel('Task', { exact: true }).selectOption('iso');
  await page.getByLabel('Target radius min (m)').fill('0.2');
  await page.getByRole('button', { name: 'Start the training' }).click();
  await page.getByText('must not be less than the target radius min (0.2)').waitFor();
  await page.getByLabel('Target radius min (m)').fill('0.05');
  await page.getByLabel('Training budget (total environment steps)').fill('4096');
  await screenshot(page, '10-new-training');
  await page.getByRole('button', { name: 'Start the training' }).click();
  await page.waitForURL(/#\/jobs\/[0-9a-f-]{36}$/);
  const jobId = page.url().split('/').pop();
  const { config } = await apiGet(`/jobs/${jobId}`);
  check(config.training.init_from === 'shipped:pointing' && config.training.total_steps === 4096, `training config ${JSON.stringify(config.training)}`);
  check(config.task_params.variant === 'iso' && config.curriculum.length === 0, `task ${JSON.stringify(config.task_params)}, curriculum ${JSON.stringify(config.curriculum)}`);
  check(config.perception.target === true, "the shipped user's perception was not kept");
  await page.getByRole('button', { name: 'Cancel job' }).click();
  await page.locator('.status-row [data-status="cancelled"], .status-row [data-status="cancelling"]').waitFor();
  log(`step: training ${jobId} submitted from the form (from the shipped user, ISO targets) and cancelled`);
}

async function deleteDevice(page) {
  await page.getByRole('link', { name: 'Devices' }).click();
  const card = page.locator('li.device', { hasText: 'panel' });
  await card.getByRole('button', { name: 'Delete panel' }).click();
  const dialog = page.getByRole('dialog', { name: 'Delete panel?' });
  await dialog.waitFor();
  await dialog.getByRole('button', { name: 'Keep it' }).click();
  check(await card.isVisible(), 'the device went although the deletion was not confirmed');
  await card.getByRole('button', { name: 'Delete panel' }).click();
  await dialog.getByRole('button', { name: 'Delete device' }).click();
  await card.waitFor({ state: 'detached' });
  check((await apiGet('/devices')).length === 0, 'the device is still stored');
  log('step: device deleted after confirmation');
}

/** A keypad of 0.5 cm keys: the shipped user that sees learnt 1-15 cm targets, so its evaluation starts with the
 * user that reads them, and the form says why. */
async function smallKeysStartWithTheUserThatReads(page) {
  const sites = [0.07, 0, -0.07].map((y, index) => `<site name="target_${index + 1}" pos="-0.012 ${y} 0" size="0.005"/>`);
  const keypad = `<mujoco model="keys"><worldbody><body name="keys"><geom name="plate" type="box" size="0.01 0.12 0.04"/>${sites.join('')}</body></worldbody></mujoco>`;
  const upload = new FormData();
  upload.append('file', new Blob([keypad], { type: 'text/xml' }), 'keys.xml');
  const device = await apiPost('/devices', upload);
  check(JSON.stringify(device.summary.site_radii_m) === '[0.005,0.005,0.005]', `site radii listed as ${JSON.stringify(device.summary.site_radii_m)}`);
  // The list shows the upload once the page is built again.
  await page.getByRole('link', { name: 'Jobs', exact: true }).click();
  await page.getByRole('link', { name: 'Devices', exact: true }).click();
  await page.locator(`li.device[data-device-id="${device.id}"]`).getByRole('button', { name: 'Evaluate on this device' }).click();
  await page.locator('form.job-form').waitFor();
  const chosen = await page.getByLabel('Trained user', { exact: true }).inputValue();
  check(chosen === 'shipped:pointing', `on 0.5 cm keys the form starts with ${chosen}`);
  const why = await page.locator('.user-choice').textContent();
  check(why.includes('smallest target is 0.5 cm') && why.includes('targets of 1 cm and more') && why.includes('pointing_vision'), `the form says: ${why}`);
  log(`step: on a keypad of 0.5 cm keys the form starts with the user that reads them: ${why}`);
}

async function signOut(page) {
  await page.getByRole('button', { name: 'Sign out' }).click();
  await page.getByRole('heading', { name: 'Sign in' }).waitFor();
  check((await page.evaluate(() => sessionStorage.getItem('simuser.token'))) === null, 'the token outlived the sign-out');
  log('step: signed out');
}

await runFlow(async (page, checkPageErrors) => {
  await signIn(page);
  const device = await uploadDevices(page);
  const jobId = await startEvaluation(page, device);
  // A second evaluation to compare with, queued behind the first: the paper's ISO circle, no device.
  const second = await apiPost('/jobs', { kind: 'evaluate', task: { user: 'shipped:pointing', episodes: 1, rate_hz: RATE_HZ, variant: 'iso' } });
  await watchProgress(page, jobId);
  await checkResults(page, jobId);
  await downloadFiles(page, jobId);
  let replayError = null;
  try {
    await openReplay(page);
  } catch (error) {
    // Go on with the rest of the flow, and fail at the end.
    replayError = error;
    log(`step: REPLAY FAILED: ${error.message}`);
  }
  await waitForJob(second.id, EVALUATION_TIMEOUT_MS);
  await jobsList(page, [jobId, second.id]);
  await compare(page, jobId, second.id);
  await startAndCancelTraining(page);
  await deleteDevice(page);
  await smallKeysStartWithTheUserThatReads(page);
  await signOut(page);
  checkPageErrors();
  if (replayError) throw replayError;
});
