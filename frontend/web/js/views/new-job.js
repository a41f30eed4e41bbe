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
import { deviceUser } from '../users.js';
import { validateEvaluateTask, validateTrainTask } from '../validate.js';

const DEFAULT_TOTAL_STEPS = 1_000_000;
/** The task that operates a device's elements, and the shipped users a training of it may start from besides its
 * own: choice reaction's observe what it observes (a button to press, touch), so their weights carry over. */
const DEVICE_TASK = 'device';
const DEVICE_TASK_STARTS = ['device', 'choice_reaction'];

/** Whether a device has elements a user can operate (buttons, switches, knobs, sliders, sticks). */
export function isOperable(device) {
  return (device?.summary.elements ?? []).some((element) => element.kind !== 'display');
}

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
  const pointingTask = findTask(tasks, DEFAULT_TASK);
  const deviceTask = findTask(tasks, DEVICE_TASK);
  fields.variant = field('Task', taskSelect, {
    name: 'variant',
    hint: plainText(propertiesOf(pointingTask.parameters).variant?.description),
  });

  // Trained user (evaluation) or starting point (training).
  const userSelect = h('select', { name: 'user' });
  fields.user = field('Trained user', userSelect, {
    name: 'user',
    hint: 'A user shipped with simuser, or one of your succeeded training jobs.',
  });
  // Only a user of the task the form trains (or, on a device, one that observes the same) can start a training.
  const startSelect = h('select', { name: 'init_from' });
  let startsShown = null;
  const syncStarts = () => {
    const taskInfo = trainedTask();
    if (startsShown === taskInfo.name) return;
    startsShown = taskInfo.name;
    const starts = taskInfo.name === DEVICE_TASK ? DEVICE_TASK_STARTS : [taskInfo.name];
    const offered = users.filter((user) => user.source === 'shipped' && starts.includes(taskOf(user)));
    replace(startSelect, h('option', { value: '' }, 'Nothing: random initial weights'),
      offered.map((user) => h('option', { value: user.id }, `Shipped user ${user.name}`)));
    // On a device, start where the weights carry over.
    if (taskInfo.name === DEVICE_TASK && offered.length) startSelect.value = offered[0].id;
  };
  fields.init_from = field('Start from', startSelect, {
    name: 'init_from',
    hint: 'Fine-tune a shipped user: the run takes its config (perception, control, network) and weights, with the task parameters below throughout (no curriculum).',
  });
  userSelect.append(...users.map((user) => userOption(user, tasks)));
  const chosenUser = () => users.find((user) => user.id === userSelect.value);
  /** The evaluated user's task: what its targets, device and task parameters may be (none for some tasks). */
  const evaluatedTask = () => findTask(tasks, taskOf(chosenUser())) ?? pointingTask;
  const preselected = query.get('user');
  if (preselected && users.some((user) => user.id === preselected)) userSelect.value = preselected;
  else if (query.get('device')) {
    // On a device its look matters: a shipped user that sees, unless it never learnt targets as small as the device's.
    const { user, why } = deviceUser(users, tasks, devices.find((device) => device.id === query.get('device')));
    if (user) userSelect.value = user.id;
    if (why) {
      const note = h('p', { class: 'hint user-choice' }, why);
      fields.user.append(note);
      userSelect.addEventListener('change', () => note.remove(), { once: true });
    }
  }

  // Device and its placement: evaluated on, or (a device with elements) trained on.
  const deviceSelect = h('select', { name: 'device' });
  fields.device = field('Device', deviceSelect, { name: 'device' });
  const wantedDevice = query.get('device');
  let devicesShown = null;
  const syncDeviceOptions = () => {
    const training = kind() === 'train';
    if (devicesShown === training) return;
    devicesShown = training;
    const chosen = deviceSelect.value || wantedDevice;
    const offered = training ? devices.filter(isOperable) : devices;
    replace(deviceSelect,
      h('option', { value: '' }, training ? 'No device: pointing at the task’s targets' : 'No device: the task’s targets only'),
      offered.map((device) => h('option', { value: device.id }, `${device.name} (${device.filename})`)));
    deviceSelect.value = offered.some((device) => device.id === chosen) ? chosen : '';
  };
  // Placed as pointing declares it (the device task's bounds are the same): its defaults, bounds and description.
  Object.assign(fields, placementFields(pointingTask.takes_devices ? pointingTask : tasks.find((task) => task.takes_devices)));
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
  /** What a training trains: the device task on a device with elements, else pointing. */
  const trainedTask = () => (kind() === 'train' && deviceTask && isOperable(selectedDevice()) ? deviceTask : pointingTask);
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
    const shown = evaluating ? `evaluate:${userSelect.value}` : `train:${trainedTask().name}:${startSelect.value}`;
    if (shown === paramsShown) return;
    paramsShown = shown;
    const config = evaluating ? chosenUser()?.config : startConfig();
    // A start of another task (choice reaction for the device task) brings no parameters of this one.
    const sameTask = evaluating || taskOf(users.find((user) => user.id === startSelect.value)) === trainedTask().name;
    renderParams(evaluating ? evaluatedTask() : trainedTask(), sameTask ? config?.task_params : undefined);
  };

  // What the user does with the device (the device task's goal), from its declaration.
  const goalSchema = propertiesOf(deviceTask?.job_parameters ?? {}).goal;
  const goalSelect = h('select', { name: 'goal' },
    (goalSchema?.enum ?? []).map((goal) => h('option', { value: goal, selected: goal === 'choice_reaction' }, goal.replaceAll('_', ' '))));
  fields.goal = field('Goal on the device', goalSelect, { name: 'goal', hint: plainText(goalSchema?.description) });

  const totalSteps = numberInput(DEFAULT_TOTAL_STEPS, { step: 1000, min: 1, name: 'total_steps' });
  fields.total_steps = field('Training budget (total environment steps)', totalSteps, {
    name: 'total_steps',
    hint: 'About 1,300 steps/s on two CPU cores: 1,000,000 steps take about 13 minutes.',
  });

  const deviceSet = h('fieldset', {}, h('legend', {}, 'Device'), fields.device, placement);
  const evaluateSection = h('div', {},
    h('fieldset', {}, h('legend', {}, 'Evaluation'), h('div', { class: 'grid' }, fields.episodes, fields.rate_hz, fields.seed)));
  const trainSection = h('div', {}, h('fieldset', {}, h('legend', {}, 'Budget'), fields.total_steps));
  const submit = h('button', { type: 'submit', class: 'primary' }, 'Start');

  let chosenVariant = null;
  taskSelect.addEventListener('change', () => {
    chosenVariant = taskSelect.value;
  });
  const syncTasks = () => {
    const taskInfo = kind() === 'evaluate' ? evaluatedTask() : trainedTask();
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
    // Target sites matter where they are the targets: pointing's device variant.
    fields.target_sites.hidden = kind() === 'train' || !evaluatedTask().variants.includes(DEVICE_VARIANT);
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
    syncDeviceOptions();
    syncStarts();
    fields.target_sites.hidden = !evaluating || !evaluatedTask().variants.includes(DEVICE_VARIANT);
    evaluateSection.hidden = !evaluating;
    trainSection.hidden = evaluating;
    fields.user.hidden = !evaluating;
    fields.init_from.hidden = evaluating;
    fields.variant.hidden = !(evaluating ? evaluatedTask() : trainedTask()).variants.length;
    deviceSet.hidden = evaluating ? !evaluatedTask().takes_devices : !deviceTask;
    fields.goal.hidden = evaluating || trainedTask().name !== DEVICE_TASK;
    submit.textContent = evaluating ? 'Start the evaluation' : 'Start the training';
    syncTasks();
    syncParams();
  };
  for (const radio of kindRadios) radio.addEventListener('change', syncKind);
  userSelect.addEventListener('change', syncKind);
  startSelect.addEventListener('change', syncParams);
  deviceSelect.addEventListener('change', () => {
    syncDevice();
    if (kind() === 'train') syncKind();
  });
  syncDeviceOptions();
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
    const taskInfo = trainedTask();
    const sameTask = taskOf(users.find((user) => user.id === startSelect.value)) === taskInfo.name;
    const task = {
      ...(base ?? {}),
      task: taskInfo.name,
      task_params: { ...(sameTask ? (base?.task_params ?? {}) : {}), ...parameterValues(paramInputs) },
      training: { ...(base?.training ?? {}), total_steps: totalSteps.valueAsNumber },
    };
    if (taskInfo.variants.length) task.task_params.variant = taskSelect.value;
    if (taskInfo.name === DEVICE_TASK) task.task_params.goal = goalSelect.value;
    if (base) {
      task.training.init_from = startSelect.value;
      delete task.curriculum;
    }
    const device = taskInfo.name === DEVICE_TASK ? selectedDevice() : null;
    if (device) return { kind: 'train', task, device: { id: device.id, position_m: fields.position_m.values(), euler_deg: fields.euler_deg.values() } };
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
        : validateTrainTask(body.task, { taskInfo: trainedTask() });
      const send = async () => {
        const job = await api.submitJob(body);
        notice(`${body.kind === 'evaluate' ? 'Evaluation' : 'Training'} ${shortId(job.id)} queued.`);
        navigate(`/jobs/${job.id}`);
      };
      return { errors, send };
    },
  });
  form.append(kindSet, fields.variant, fields.user, fields.init_from, deviceSet, fields.goal, evaluateSection, paramsSet, trainSection, formError,
    h('div', { class: 'actions' }, submit));
  return form;
}
