// New job: evaluate a trained user (optionally on a device) or train one; checked here as the API checks it.

import { api } from '../api.js';
import { field, h, replace, uniqueId } from '../dom.js';
import { shortId } from '../format.js';
import { navigate, notice } from '../ui.js';
import {
  DEFAULT_PLACEMENT,
  EVALUATE_LIMITS,
  PLACEMENT_LIMITS,
  TARGET_SITE_PREFIX,
  validateEvaluateTask,
  validateTrainTask,
} from '../validate.js';

/** The tasks the form offers, as task kinds: their target layout for an evaluation and for a training. */
const TASKS = [
  { kind: 'pointing', label: 'Pointing at random targets (the paper’s plane)', variant: 'random' },
  { kind: 'pointing_iso', label: 'Pointing, ISO 9241-9 circle of targets', variant: 'iso' },
];
const DEVICE_TARGETS = { kind: 'device', label: 'Pointing at the device’s target sites', variant: 'device' };

/** The task a trained user was trained for (its run config's; pointing when unset, as the API's default). */
const taskOf = (user) => user?.config?.task ?? 'pointing';

/** Defaults of the form: the API's for an evaluation, PointingConfig's for a training. */
const EVALUATE_DEFAULTS = { episodes: 100, rate_hz: 100, seed: 0 };
const TASK_PARAMS = [
  ['targets_per_episode', 'Targets per episode', 14, { step: 1, min: 1 }],
  ['target_radius_min_m', 'Smallest target radius (m)', 0.05, { step: 0.005, min: 0.005 }],
  ['target_radius_max_m', 'Largest target radius (m)', 0.15, { step: 0.005, min: 0.005 }],
  ['dwell_time_s', 'Dwell time to hit (s)', 0.5, { step: 0.05, min: 0.05 }],
  ['trial_timeout_s', 'Trial timeout (s)', 4.0, { step: 0.5, min: 0.5 }],
];
const DEFAULT_TOTAL_STEPS = 1_000_000;

function numberInput(value, attributes = {}) {
  return h('input', { type: 'number', inputmode: 'decimal', value: String(value), ...attributes });
}

/** Three number inputs (x, y, z) in one fieldset, with one error slot for the group. */
function vectorField(legend, values, axisLabels, { hint, step, min, max }) {
  const inputs = values.map((value) => numberInput(value, { step, min, max, class: 'short' }));
  const errorNode = h('p', { class: 'field-error', id: uniqueId('vector-error'), hidden: true });
  const group = h('fieldset', { class: 'vector' },
    h('legend', {}, legend),
    hint ? h('p', { class: 'hint' }, hint) : null,
    h('div', { class: 'vector-inputs' },
      inputs.map((input, axis) => {
        input.id = uniqueId('axis');
        input.setAttribute('aria-describedby', errorNode.id);
        return h('div', { class: 'axis' }, h('label', { for: input.id }, axisLabels[axis]), input);
      })),
    errorNode);
  group.values = () => inputs.map((input) => input.valueAsNumber);
  // With an error, the inputs out of bounds are marked (all three when none is, e.g. one is empty).
  const outOfBounds = (input) => !(input.valueAsNumber >= min && input.valueAsNumber <= max);
  group.showError = (message) => {
    errorNode.textContent = message ?? '';
    errorNode.hidden = !message;
    const marked = inputs.some(outOfBounds) ? inputs.filter(outOfBounds) : inputs;
    for (const input of inputs) {
      if (message && marked.includes(input)) input.setAttribute('aria-invalid', 'true');
      else input.removeAttribute('aria-invalid');
    }
  };
  group.focus = () => (inputs.find(outOfBounds) ?? inputs[0]).focus();
  for (const input of inputs) input.addEventListener('input', () => group.showError(null));
  return group;
}

export async function renderNewJob(root, { query, signal }) {
  root.append(h('h1', {}, 'New job'));
  const loading = h('p', { class: 'muted' }, 'Loading your trained users and devices…');
  root.append(loading);
  let users;
  let devices;
  try {
    [users, devices] = await Promise.all([api.trainedUsers(), api.devices()]);
  } catch (error) {
    replace(loading, h('span', { class: 'error', role: 'alert' }, `The form could not be loaded: ${error.message}`));
    return;
  }
  if (signal.aborted) return;
  loading.remove();
  root.append(buildForm({ users, devices, query }));
}

function buildForm({ users, devices, query }) {
  const fields = {};
  const formError = h('div', { class: 'error', role: 'alert', hidden: true, dataset: { testid: 'form-error' } });

  // What to run.
  const startAsTraining = query.get('kind') === 'train';
  const kindRadios = ['evaluate', 'train'].map((kind) =>
    h('input', { type: 'radio', name: 'kind', value: kind, id: `kind-${kind}`, checked: (kind === 'train') === startAsTraining }));
  const kindLabels = { evaluate: 'Evaluate a trained user', train: 'Train a new user' };
  const kindSet = h('fieldset', {}, h('legend', {}, 'What to run'),
    kindRadios.map((radio) => h('div', { class: 'choice' }, radio, h('label', { for: radio.id }, kindLabels[radio.value]))));
  const kind = () => kindRadios.find((radio) => radio.checked).value;

  // Task kind and targets.
  const taskSelect = h('select', { name: 'task' });
  fields.variant = field('Task', taskSelect, { name: 'variant' });

  // Trained user (evaluation) or starting point (training).
  const userSelect = h('select', { name: 'user' });
  fields.user = field('Trained user', userSelect, {
    name: 'user',
    hint: 'A user shipped with simuser, or one of your succeeded training jobs.',
  });
  // The form trains pointing users, so only a pointing user can start one.
  const startSelect = h('select', { name: 'init_from' },
    h('option', { value: '' }, 'Nothing: random initial weights'),
    users.filter((user) => user.source === 'shipped' && taskOf(user) === 'pointing')
      .map((user) => h('option', { value: user.id }, `Shipped user ${user.name}`)));
  fields.init_from = field('Start from', startSelect, {
    name: 'init_from',
    hint: 'Fine-tune a shipped user: the run takes its config (perception, control, network) and weights, with the task parameters below throughout (no curriculum).',
  });
  for (const user of users) {
    const label = user.source === 'shipped' ? `Shipped: ${user.name}` : `Training ${shortId(user.id)} (${(user.config?.training?.total_steps ?? 0).toLocaleString('en')} steps)`;
    userSelect.append(h('option', { value: user.id }, taskOf(user) === 'pointing' ? label : `${label} — ${taskOf(user).replace('_', ' ')} task`));
  }
  /** Targets, devices and task parameters are pointing's; a user of another task is evaluated on its own. */
  const pointingUser = () => taskOf(users.find((user) => user.id === userSelect.value)) === 'pointing';
  const preselected = query.get('user');
  if (preselected && users.some((user) => user.id === preselected)) userSelect.value = preselected;

  // Device and its placement (evaluation only).
  const deviceSelect = h('select', { name: 'device' },
    h('option', { value: '' }, 'No device: the task’s targets only'),
    devices.map((device) => h('option', { value: device.id }, `${device.name} (${device.filename})`)));
  fields.device = field('Device', deviceSelect, { name: 'device' });
  const wantedDevice = query.get('device');
  if (wantedDevice && devices.some((device) => device.id === wantedDevice)) deviceSelect.value = wantedDevice;
  fields.position_m = vectorField('Position of the device’s origin (m)', DEFAULT_PLACEMENT.position_m, ['forward (x)', 'left (y)', 'up (z)'], {
    hint: 'Relative to the user’s right shoulder; the default is the centre of the paper’s target plane, 55 cm ahead and 10 cm to the right.',
    step: 0.01, ...PLACEMENT_LIMITS.position_m,
  });
  fields.euler_deg = vectorField('Orientation (MJCF euler angles, degrees)', DEFAULT_PLACEMENT.euler_deg, ['about x', 'about y', 'about z'], {
    step: 1, ...PLACEMENT_LIMITS.euler_deg,
  });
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

  // Evaluation settings.
  const episodes = numberInput(EVALUATE_DEFAULTS.episodes, { step: 1, ...EVALUATE_LIMITS.episodes, name: 'episodes' });
  fields.episodes = field('Episodes', episodes, { name: 'episodes', hint: 'Deterministic episodes; each has the task’s targets one after another (14 on the paper’s plane).' });
  const rate = numberInput(EVALUATE_DEFAULTS.rate_hz, { step: 10, ...EVALUATE_LIMITS.rate_hz, name: 'rate_hz' });
  fields.rate_hz = field('Control rate (Hz)', rate, { name: 'rate_hz', hint: 'How often the policy acts; the paper evaluates at 100 Hz.' });
  const seed = numberInput(EVALUATE_DEFAULTS.seed, { step: 1, ...EVALUATE_LIMITS.seed, name: 'seed' });
  fields.seed = field('Seed', seed, { name: 'seed' });

  // Training settings.
  const paramInputs = {};
  for (const [name, label, value, attributes] of TASK_PARAMS) {
    paramInputs[name] = numberInput(value, { ...attributes, name });
    fields[name] = field(label, paramInputs[name], { name });
  }
  const totalSteps = numberInput(DEFAULT_TOTAL_STEPS, { step: 1000, min: 1, name: 'total_steps' });
  fields.total_steps = field('Training budget (total environment steps)', totalSteps, {
    name: 'total_steps',
    hint: 'About 1,300 steps/s on two CPU cores: 1,000,000 steps take about 13 minutes.',
  });

  const deviceSet = h('fieldset', {}, h('legend', {}, 'Device'), fields.device, placement);
  const evaluateSection = h('div', {},
    deviceSet,
    h('fieldset', {}, h('legend', {}, 'Evaluation'), h('div', { class: 'grid' }, fields.episodes, fields.rate_hz, fields.seed)));
  const trainSection = h('div', {},
    h('fieldset', {}, h('legend', {}, 'Task parameters'), h('div', { class: 'grid' }, TASK_PARAMS.map(([name]) => fields[name]))),
    h('fieldset', {}, h('legend', {}, 'Budget'), fields.total_steps));
  const submit = h('button', { type: 'submit', class: 'primary' }, 'Start');

  const syncTasks = () => {
    const options = [...TASKS, ...(kind() === 'evaluate' && selectedDevice() ? [DEVICE_TARGETS] : [])];
    const previous = taskSelect.value;
    replace(taskSelect, options.map((task) => h('option', { value: task.variant }, `${task.label} (${task.kind})`)));
    taskSelect.value = options.some((task) => task.variant === previous) ? previous : options[0].variant;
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
    const hadDevice = taskSelect.value === 'device';
    syncTasks();
    if (device && !hadDevice) taskSelect.value = 'device';
  };
  const syncKind = () => {
    const evaluating = kind() === 'evaluate';
    evaluateSection.hidden = !evaluating;
    trainSection.hidden = evaluating;
    fields.user.hidden = !evaluating;
    fields.init_from.hidden = evaluating;
    fields.variant.hidden = evaluating && !pointingUser();
    deviceSet.hidden = evaluating && !pointingUser();
    submit.textContent = evaluating ? 'Start the evaluation' : 'Start the training';
    syncTasks();
  };
  for (const radio of kindRadios) radio.addEventListener('change', syncKind);
  userSelect.addEventListener('change', syncKind);
  deviceSelect.addEventListener('change', syncDevice);
  syncDevice();
  syncKind();
  if (!users.length) fields.user.showError('No trained users: the server ships none and you have no succeeded training yet.');

  /** The request body as the form stands. */
  const build = () => {
    if (kind() === 'evaluate') {
      const task = { user: userSelect.value, episodes: episodes.valueAsNumber, rate_hz: rate.valueAsNumber, seed: seed.valueAsNumber };
      if (!pointingUser()) return { kind: 'evaluate', task };
      task.variant = taskSelect.value;
      const device = selectedDevice();
      if (device) {
        const ticked = siteBoxes().filter((box) => box.checked).map((box) => box.value);
        const byDefault = device.summary.sites.filter((site) => site.startsWith(TARGET_SITE_PREFIX));
        const isDefault = byDefault.length > 0 && ticked.length === byDefault.length && ticked.every((site) => byDefault.includes(site));
        task.device = {
          id: device.id,
          position_m: fields.position_m.values(),
          euler_deg: fields.euler_deg.values(),
          // null: the API's default (every target* site); the sites matter only when they are the targets.
          target_sites: isDefault || task.variant !== 'device' ? null : ticked,
        };
      }
      return { kind: 'evaluate', task };
    }
    const base = users.find((user) => user.id === startSelect.value)?.config;
    const params = Object.fromEntries(TASK_PARAMS.map(([name]) => [name, paramInputs[name].valueAsNumber]));
    const task = {
      ...(base ?? {}),
      task: 'pointing',
      task_params: { ...(base?.task_params ?? {}), ...params, variant: taskSelect.value },
      training: { ...(base?.training ?? {}), total_steps: totalSteps.valueAsNumber },
    };
    if (base) {
      task.training.init_from = startSelect.value;
      delete task.curriculum;
    }
    return { kind: 'train', task };
  };

  const showErrors = (errors) => {
    for (const [name, node] of Object.entries(fields)) node.showError?.(errors[name] ?? null);
    const first = Object.keys(fields).find((name) => errors[name] && !fields[name].closest('[hidden]'));
    if (first) {
      const node = fields[first];
      if (typeof node.focus === 'function' && node.tagName === 'FIELDSET') node.focus();
      else node.querySelector('input, select')?.focus();
    }
    const unplaced = Object.entries(errors).filter(([name]) => !fields[name]);
    return { first, unplaced };
  };

  const form = h('form', { class: 'card job-form', novalidate: true },
    kindSet, fields.variant, fields.user, fields.init_from, evaluateSection, trainSection, formError,
    h('div', { class: 'actions' }, submit));
  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    formError.hidden = true;
    const body = build();
    const errors = body.kind === 'evaluate'
      ? validateEvaluateTask(body.task, { deviceSites: selectedDevice()?.summary.sites ?? null })
      : validateTrainTask(body.task);
    const { first, unplaced } = showErrors(errors);
    if (first || unplaced.length) {
      if (unplaced.length) showFormError(formError, unplaced.map(([name, message]) => `${name}: ${message}`).join('; '));
      return;
    }
    submit.disabled = true;
    try {
      const job = await api.submitJob(body);
      notice(`${body.kind === 'evaluate' ? 'Evaluation' : 'Training'} ${shortId(job.id)} queued.`);
      navigate(`/jobs/${job.id}`);
    } catch (error) {
      showFormError(formError, `The API did not take the job: ${error.message}`);
      if (Array.isArray(error.detail)) {
        // Point at the fields the API named, where the form has them.
        const named = {};
        for (const item of error.detail) {
          const name = [...(item.loc ?? [])].reverse().find((part) => typeof part === 'string' && fields[part]);
          if (name) named[name] = item.msg;
        }
        showErrors(named);
      }
    } finally {
      submit.disabled = false;
    }
  });
  return form;
}

function showFormError(box, message) {
  box.textContent = message;
  box.hidden = false;
}
