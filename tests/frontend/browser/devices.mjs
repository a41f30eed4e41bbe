// Training a user on a designer's own device in Debian's Chromium, against a running platform: a panel of four
// spring buttons and a display (MJCF written here) uploaded, its elements listed on its card, "Train a user on this
// device" opening the training form on the device task with the shipped choice-reaction user as the start, the
// training followed to its end, and the trained user evaluated on its device by default.
//
// Usage: node devices.mjs  with SIMUSER_URL, SIMUSER_TOKEN and SCREENSHOT_DIR set; "flow: passed" at the end.

import { apiGet, apiPost, check, log, runFlow, screenshot, signIn, waitForJob } from './common.mjs';

const TRAINING_TIMEOUT_MS = Number(process.env.TRAINING_TIMEOUT_S ?? 420) * 1000;
/** One rollout of the default PPO settings (16 environments × 128 steps). */
const STEPS = 2048;

function button(index, y, z, rgba) {
  return `<body name="b${index}" pos="0 ${y} ${z}">
      <joint name="button_${index}" type="slide" axis="1 0 0" range="0 0.01" stiffness="150" damping="1"/>
      <geom type="cylinder" size="0.025 0.008" pos="-0.02 0 0" euler="0 90 0" rgba="${rgba}" mass="0.01"/>
    </body>`;
}

const PANEL_XML = `<mujoco model="four buttons">
  <worldbody>
    <geom name="board" type="box" size="0.01 0.2 0.2" pos="0.01 0 0.05" rgba="0.5 0.5 0.55 1"/>
    <geom name="display_stimulus" type="box" size="0.002 0.07 0.04" pos="-0.002 0 0.18" rgba="0.05 0.05 0.05 1"
          contype="0" conaffinity="0"/>
    ${button(0, 0.09, 0.05, '0.9 0.1 0.1 1')}
    ${button(1, -0.09, 0.05, '0.1 0.8 0.1 1')}
    ${button(2, 0.09, -0.07, '0.1 0.2 0.9 1')}
    ${button(3, -0.09, -0.07, '0.9 0.85 0.1 1')}
  </worldbody>
</mujoco>
`;

async function uploadPanel(page) {
  const upload = new FormData();
  upload.append('file', new Blob([PANEL_XML], { type: 'text/xml' }), 'four-buttons.xml');
  const device = await apiPost('/devices', upload);
  await page.getByRole('link', { name: 'Devices', exact: true }).click();
  const card = page.locator(`li.device[data-device-id="${device.id}"]`);
  const elements = await card.locator('[data-testid="elements"]').textContent();
  check(elements === '4 buttons (button_0, button_1, button_2, button_3), 1 display (display_stimulus)', `elements shown: ${elements}`);
  log(`step: device ${device.id} uploaded; its card lists ${elements}`);
  return { device, card };
}

async function trainOnIt(page, device, card) {
  await card.getByRole('button', { name: 'Train a user on this device' }).click();
  await page.locator('form.job-form').waitFor();
  check(await page.getByLabel('Train a new user').isChecked(), 'the form does not start as a training');
  check(await page.getByLabel('Device', { exact: true }).inputValue() === device.id, 'the device is not chosen');
  check(await page.getByLabel('Start from').inputValue() === 'shipped:choice_reaction', 'the start is not the shipped choice-reaction user');
  check(await page.getByLabel('Goal on the device').inputValue() === 'choice_reaction', 'the goal is not choice reaction');
  check(await page.getByLabel('Task', { exact: true }).isHidden(), 'pointing layouts are offered for the device task');
  await page.getByLabel('forward (x)').fill('0.5');
  await page.getByLabel('up (z)').fill('-0.15');
  await page.getByLabel('Trials per episode').fill('4');
  await page.getByLabel('Training budget (total environment steps)').fill(String(STEPS));
  await screenshot(page, '17-train-on-device');
  await page.getByRole('button', { name: 'Start the training' }).click();
  await page.waitForURL(/#\/jobs\/[0-9a-f-]{36}$/);
  const jobId = page.url().split('/').pop();
  const job = await waitForJob(jobId, TRAINING_TIMEOUT_MS);
  check(job.device_id === device.id && job.config.task === 'device', `trained ${job.config.task} on ${job.device_id}`);
  check(job.config.task_params.goal === 'choice_reaction' && job.config.task_params.trials_per_episode === 4, `task ${JSON.stringify(job.config.task_params)}`);
  check(JSON.stringify(job.config.task_params.device_position_m) === '[0.5,-0.1,-0.15]', `placed at ${job.config.task_params.device_position_m}`);
  check(job.config.training.init_from === 'shipped:choice_reaction', `started from ${job.config.training.init_from}`);
  await page.getByRole('link', { name: 'Evaluate this user' }).waitFor();
  await screenshot(page, '18-trained-on-device');
  log(`step: training ${jobId} on the device succeeded after ${job.progress.steps_done} steps`);
  return jobId;
}

async function evaluateOnIt(page, device, trainingId) {
  await page.getByRole('link', { name: 'Evaluate this user' }).click();
  await page.locator('form.job-form').waitFor();
  check(await page.getByLabel('Trained user', { exact: true }).inputValue() === trainingId, 'the trained user is not chosen');
  check(await page.getByText('Target sites', { exact: true }).isHidden(), 'target sites are asked for on the device task');
  await page.getByLabel('Episodes').fill('1');
  await page.getByRole('button', { name: 'Start the evaluation' }).click();
  await page.waitForURL(/#\/jobs\/[0-9a-f-]{36}$/);
  const jobId = page.url().split('/').pop();
  const job = await waitForJob(jobId, TRAINING_TIMEOUT_MS);
  check(job.device_id === device.id, `evaluated on ${job.device_id}, trained on ${device.id}`);
  const summary = await apiGet(`/jobs/${jobId}/summary`);
  check(summary.goal === 'choice_reaction' && summary.trials === 4, `summary ${summary.goal}, ${summary.trials} trials`);
  await page.getByRole('heading', { name: 'Results' }).waitFor();
  log(`step: evaluated on its device by default: ${summary.headline}`);
}

await runFlow(async (page, checkPageErrors) => {
  await signIn(page);
  const { device, card } = await uploadPanel(page);
  const trainingId = await trainOnIt(page, device, card);
  await evaluateOnIt(page, device, trainingId);
  checkPageErrors();
});
