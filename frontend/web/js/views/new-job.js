// New job: evaluate a trained user (optionally on a device) or train one; checked here as the API checks it.
// The task parameters, target layouts and device placement come from the tasks' declarations (GET /api/v1/tasks),
// the evaluation's own bounds and defaults from the API's OpenAPI document.

import { api } from '../api.js';
import { field, h, replace, uniqueId } from '../dom.js';
import { shortId } from '../format.js';
import {
  DEFAULT_TASK,
  numberInput,
  parameterInputs,
  parameterValues,
  placementFields,
  plainText,
  schemaInput,
  submitWhenValid,
  taskOf,
  userOption,
} from '../form.js';
import { DEVICE_VARIANT, TARGET_SITE_PREFIX, findTask, propertiesOf, requestLimits, trainingVariants } from '../schema.js';
import { navigate, notice } from '../ui.js';
import { validateEvaluateTask, validateTrainTask } from '../validate.js';

const DEFAULT_TOTAL_STEPS = 1_000_000;

export async function renderNewJob(root, { query, signal }) {
  root.append(h('h1', {}, 'New job'));
  const loading = h('p', { class: 'muted' }, 'Loading your trained users and devices…');
  root.append(loading);
  let users;
  let devices;
  let tasks;
  let openapi;
  try {
    [users, devices, tasks, openapi] = await Promise.all([api.trainedUsers(), api.devices(), api.tasks(), api.openapi()]);
  } catch (error) {
    replace(loading, h('span', { class: 'error', role: 'alert' }, `The form could not be loaded: ${error.message}`));
    return;
  }
  if (signal.aborted) return;
  loading.remove();
  root.append(buildForm({ users, devices, tasks: tasks.tasks, limits: requestLimits(openapi), query }));
}

function buildForm({ users, devices, tasks, limits, query }) {
  const fields = {};

  // What to run.
  const startAsTraining = query.get('kind') === 'train';
  const kindRadios = ['evaluate', 'train'].map((kind) =>
    h('input', { type: 'radio', name: 'kind', value: kind, id: `kind-${kind}`, checked: (kind === 'train') === startAsTraining }));
  const kindLabels = { evaluate: 'Evaluate a trained user', train: 'Train a new user' };
  const kindSet = h('fieldset', {}, h('legend', {}, 'What to run'),
    kindRadios.map((radio) => h('div', { class: 'choice' }, radio, h('label', { for: radio.id }, kindLabels[radio.value]))));
  const kind = () => kindRadios.find((radio) => radio.checked).value;

  // The task's target layout (its variant).
  const taskSelect = h('select', { name: 'task' });
  const trainedTask = findTask(tasks, DEFAULT_TASK);
  fields.variant = field('Task', taskSelect, {
    name: 'variant',
    hint: plainText(propertiesOf(trainedTask.parameters).variant?.description),
  });

  // Trained user (evaluation) or starting point (training).
  const userSelect = h('select', { name: 'user' });
  fields.user = field('Trained user', userSelect, {
    name: 'user',
    hint: 'A user shipped with simuser, or one of your succeeded training jobs.',
  });
  // Only a user of the task the form trains can start a training.
  const startSelect = h('select', { name: 'init_from' },
    h('option', { value: '' }, 'Nothing: random initial weights'),
    users.filter((user) => user.source === 'shipped' && taskOf(user) === trainedTask.name)
      .map((user) => h('option', { value: user.id }, `Shipped user ${user.name}`)));
  fields.init_from = field('Start from', startSelect, {
    name: 'init_from',
    hint: 'Fine-tune a shipped user: the run takes its config (perception, control, network) and weights, with the task parameters below throughout (no curriculum).',
  });
  userSelect.append(...users.map((user) => userOption(user, tasks)));
  const chosenUser = () => users.find((user) => user.id === userSelect.value);
  /** The evaluated user's task: what its targets, device and task parameters may be (none for some tasks). */
  const evaluatedTask = () => findTask(tasks, taskOf(chosenUser())) ?? trainedTask;
  const preselected = query.get('user');
  if (preselected && users.some((user) => user.id === preselected)) userSelect.value = preselected;

  // Device and its placement (evaluation only).
  const deviceSelect = h('select', { name: 'device' },
    h('option', { value: '' }, 'No device: the task’s targets only'),
    devices.map((device) => h('option', { value: device.id }, `${device.name} (${device.filename})`)));
  fields.device = field('Device', deviceSelect, { name: 'device' });
  const wantedDevice = query.get('device');
  if (wantedDevice && devices.some((device) => device.id === wantedDevice)) deviceSelect.value = wantedDevice;
  // Placed as the task that takes devices declares it: its defaults, bounds and description.
  Object.assign(fields, placementFields(tasks.find((task) => task.takes_devices) ?? trainedTask));
  const sitesBox = h('div', { class: 'sites' });
  const sitesError = h('p', { class: 'field-error', hidden: true });
  fields.target_sites = h('fieldset', { class: 'sites-field' },
    h('legend', {}, 'Target sites'),
    h('p', { class: 'hint' }, `The sites the user points at (each target's radius is its site's size). Ticked at first: every site whose name starts with "${TARGET_SITE_PREFIX}".`),
    sitesBox, sitesError);
  fields.target_sites.showError = (message) => {
    sitesError.textContent = message ?? '';
    sitesError.hidden = !message;
  };
  fields.target_sites.focus = () => sitesBox.querySelector('input')?.focus();
  sitesBox.addEventListener('change', () => fields.target_sites.showError(null));
  const placement = h('div', { class: 'placement' }, fields.position_m, fields.euler_deg, fields.target_sites);
  const selectedDevice = () => devices.find((device) => device.id === deviceSelect.value) ?? null;
  const siteBoxes = () => [...sitesBox.querySelectorAll('input[type=checkbox]')];

  // Evaluation settings, with the API's defaults and bounds.
  const episodes = schemaInput(limits.episodes, 'episodes', 1);
  fields.episodes = field('Episodes', episodes, { name: 'episodes', hint: 'Deterministic episodes; each has the task’s targets one after another.' });
  const rate = schemaInput(limits.rate_hz, 'rate_hz', 10);
  rate.placeholder = 'training rate';
  fields.rate_hz = field('Control rate (Hz)', rate, { name: 'rate_hz', hint: 'How often the policy acts. Empty: the user’s training rate, the one its policy acts as trained at.' });
  const seed = schemaInput(limits.seed, 'seed', 1);
  fields.seed = field('Seed', seed, { name: 'seed' });

  // Task parameters: those a job of the task may set, from its declaration. An evaluation starts from the trained
  // user's values and sends the ones changed; a training sends them all.
  const paramsGrid = h('div', { class: 'grid' });
  const paramsSet = h('fieldset', { dataset: { testid: 'task-params' } }, h('legend', {}, 'Task parameters'), paramsGrid);
  let paramInputs = [];
  let paramsShown = null;
  const renderParams = (taskInfo, values) => {
    for (const { name } of paramInputs) delete fields[name];
    paramInputs = parameterInputs(taskInfo.job_parameters, values);
    for (const { name, field: node } of paramInputs) fields[name] = node;
    replace(paramsGrid, paramInputs.map(({ field: node }) => node));
    paramsSet.hidden = !paramInputs.length;
  };
  const startConfig = () => users.find((user) => user.id === startSelect.value)?.config;
  /** The parameters shown, for whom: rendered again only when that changes, so that edits survive other changes. */
  const syncParams = () => {
    const evaluating = kind() === 'evaluate';
    const shown = evaluating ? `evaluate:${userSelect.value}` : `train:${startSelect.value}`;
    if (shown === paramsShown) return;
    paramsShown = shown;
    const config = evaluating ? chosenUser()?.config : startConfig();
    renderParams(evaluating ? evaluatedTask() : trainedTask, config?.task_params);
  };

  const totalSteps = numberInput(DEFAULT_TOTAL_STEPS, { step: 1000, min: 1, name: 'total_steps' });
  fields.total_steps = field('Training budget (total environment steps)', totalSteps, {
    name: 'total_steps',
    hint: 'About 1,300 steps/s on two CPU cores: 1,000,000 steps take about 13 minutes.',
  });

  const deviceSet = h('fieldset', {}, h('legend', {}, 'Device'), fields.device, placement);
  const evaluateSection = h('div', {},
    deviceSet,
    h('fieldset', {}, h('legend', {}, 'Evaluation'), h('div', { class: 'grid' }, fields.episodes, fields.rate_hz, fields.seed)));
  const trainSection = h('div', {}, h('fieldset', {}, h('legend', {}, 'Budget'), fields.total_steps));
  const submit = h('button', { type: 'submit', class: 'primary' }, 'Start');

  let chosenVariant = null;
  taskSelect.addEventListener('change', () => {
    chosenVariant = taskSelect.value;
  });
  const syncTasks = () => {
    const taskInfo = kind() === 'evaluate' ? evaluatedTask() : trainedTask;
    const withDevice = kind() === 'evaluate' && selectedDevice();
    const variants = kind() === 'evaluate'
      ? taskInfo.variants.filter((variant) => variant !== DEVICE_VARIANT || withDevice)
      : trainingVariants(taskInfo);
    // The layout chosen last, if this task has it: it outlives a user whose task has none.
    chosenVariant = [taskSelect.value, chosenVariant].find((variant) => variants.includes(variant)) ?? chosenVariant;
    replace(taskSelect, variants.map((variant) => h('option', { value: variant }, `${taskInfo.title}: ${variant} targets`)));
    taskSelect.value = variants.includes(chosenVariant) ? chosenVariant : (variants[0] ?? '');
  };
  const syncDevice = () => {
    const device = selectedDevice();
    placement.hidden = !device;
    replace(sitesBox, device?.summary.sites.length
      ? device.summary.sites.map((site) => {
          const box = h('input', { type: 'checkbox', value: site, id: uniqueId('site'), checked: site.startsWith(TARGET_SITE_PREFIX) });
          return h('div', { class: 'choice' }, box, h('label', { for: box.id }, site));
        })
      : h('p', { class: 'muted' }, 'This device has no named sites.'));
    const hadDevice = taskSelect.value === DEVICE_VARIANT;
    syncTasks();
    if (device && !hadDevice && evaluatedTask().variants.includes(DEVICE_VARIANT)) {
      taskSelect.value = DEVICE_VARIANT;
      chosenVariant = DEVICE_VARIANT;
    }
  };
  const syncKind = () => {
    const evaluating = kind() === 'evaluate';
    evaluateSection.hidden = !evaluating;
    trainSection.hidden = evaluating;
    fields.user.hidden = !evaluating;
    fields.init_from.hidden = evaluating;
    fields.variant.hidden = evaluating && !evaluatedTask().variants.length;
    deviceSet.hidden = evaluating && !evaluatedTask().takes_devices;
    submit.textContent = evaluating ? 'Start the evaluation' : 'Start the training';
    syncTasks();
    syncParams();
  };
  for (const radio of kindRadios) radio.addEventListener('change', syncKind);
  userSelect.addEventListener('change', syncKind);
  startSelect.addEventListener('change', syncParams);
  deviceSelect.addEventListener('change', syncDevice);
  syncDevice();
  syncKind();
  if (!users.length) fields.user.showError('No trained users: the server ships none and you have no succeeded training yet.');

  /** The request body as the form stands. */
  const build = () => {
    if (kind() === 'evaluate') {
      const task = { user: userSelect.value, episodes: episodes.valueAsNumber, seed: seed.valueAsNumber };
      // Empty: the user's training rate (the API's default).
      if (rate.value.trim() !== '') task.rate_hz = rate.valueAsNumber;
      const taskInfo = evaluatedTask();
      if (taskInfo.variants.length) task.variant = taskSelect.value;
      // Only what differs from the trained user's: the rest keep theirs.
      const changed = parameterValues(paramInputs, { changedOnly: true });
      if (Object.keys(changed).length) task.task_params = changed;
      const device = taskInfo.takes_devices ? selectedDevice() : null;
      if (device) {
        const ticked = siteBoxes().filter((box) => box.checked).map((box) => box.value);
        const byDefault = device.summary.sites.filter((site) => site.startsWith(TARGET_SITE_PREFIX));
        const isDefault = byDefault.length > 0 && ticked.length === byDefault.length && ticked.every((site) => byDefault.includes(site));
        task.device = {
          id: device.id,
          position_m: fields.position_m.values(),
          euler_deg: fields.euler_deg.values(),
          // null: the API's default (every target* site); the sites matter only when they are the targets.
          target_sites: isDefault || task.variant !== DEVICE_VARIANT ? null : ticked,
        };
      }
      return { kind: 'evaluate', task };
    }
    const base = startConfig();
    const task = {
      ...(base ?? {}),
      task: trainedTask.name,
      task_params: { ...(base?.task_params ?? {}), ...parameterValues(paramInputs), variant: taskSelect.value },
      training: { ...(base?.training ?? {}), total_steps: totalSteps.valueAsNumber },
    };
    if (base) {
      task.training.init_from = startSelect.value;
      delete task.curriculum;
    }
    return { kind: 'train', task };
  };

  const form = h('form', { class: 'card job-form', novalidate: true });
  const formError = submitWhenValid(form, {
    fields: () => fields,
    button: submit,
    lead: 'The API did not take the job:',
    prepare: () => {
      const body = build();
      const errors = body.kind === 'evaluate'
        ? validateEvaluateTask(body.task, {
            taskInfo: evaluatedTask(),
            limits,
            trainedParams: chosenUser()?.config?.task_params ?? {},
            deviceSites: selectedDevice()?.summary.sites ?? null,
          })
        : validateTrainTask(body.task, { taskInfo: trainedTask });
      const send = async () => {
        const job = await api.submitJob(body);
        notice(`${body.kind === 'evaluate' ? 'Evaluation' : 'Training'} ${shortId(job.id)} queued.`);
        navigate(`/jobs/${job.id}`);
      };
      return { errors, send };
    },
  });
  form.append(kindSet, fields.variant, fields.user, fields.init_from, evaluateSection, paramsSet, trainSection, formError,
    h('div', { class: 'actions' }, submit));
  return form;
}
