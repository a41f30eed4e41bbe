// New study: the evaluation every condition starts from (user, episodes, device and its base placement, task
// parameters), then a grid of placements or listed conditions, with the count of conditions it gives and a power
// estimate from a pilot evaluation; checked here as the API checks it, and the API's refusal shown as it says it.

import { api } from '../api.js';
import { field, h, replace, uniqueId } from '../dom.js';
import { plural, shortId } from '../format.js';
import {
  numberInput,
  parameterInputs,
  parameterValues,
  placementFields,
  schemaInput,
  submitWhenValid,
  taskOf,
  userOption,
} from '../form.js';
import { jobLabel } from '../progress.js';
import { boundsOf, findTask, parameterFields, studyLimits } from '../schema.js';
import { PLACEMENT_AXES, TASK_PARAMETER_AXIS, conditionCount, parseValues } from '../study.js';
import { actionButton, navigate, notice } from '../ui.js';
import { validateStudy } from '../validate.js';

/** The difference in mean trial time the power estimate starts at. */
const DEFAULT_DIFFERENCE_MS = 50;
/** Listed conditions the form starts with: a study compares at least two. */
const FIRST_CONDITIONS = 2;
/** The placement a listed condition may change: each vector, its components, unit and input step. */
const PLACEMENT_VECTORS = [['position_m', ['forward', 'left', 'up'], 'm', 0.01], ['euler_deg', ['about x', 'about y', 'about z'], '°', 1]];

export async function renderNewStudy(root, { signal }) {
  root.append(
    h('p', { class: 'crumbs' }, h('a', { href: '#/studies' }, '← All studies')),
    h('h1', {}, 'New study'));
  const loading = h('p', { class: 'muted' }, 'Loading your trained users, devices and evaluations…');
  root.append(loading);
  let users;
  let devices;
  let tasks;
  let openapi;
  let pilots;
  try {
    [users, devices, tasks, openapi, pilots] = await Promise.all([
      api.trainedUsers(), api.devices(), api.tasks(), api.openapi(), api.jobs({ kind: 'evaluate', status: 'succeeded', limit: 200 }),
    ]);
  } catch (error) {
    replace(loading, h('span', { class: 'error', role: 'alert' }, `The form could not be loaded: ${error.message}`));
    return;
  }
  if (signal.aborted) return;
  if (!devices.length) {
    replace(loading, 'A study places a device in front of the user: ', h('a', { href: '#/devices' }, 'upload one first.'));
    return;
  }
  loading.remove();
  root.append(buildForm({ users, devices, tasks: tasks.tasks, limits: studyLimits(openapi), pilots: pilots.items }));
}

function buildForm({ users, devices, tasks, limits, pilots }) {
  const fields = {};
  const deviceTask = tasks.find((task) => task.takes_devices);
  // A study moves a device: only users of a task that takes one.
  const studyUsers = users.filter((user) => findTask(tasks, taskOf(user))?.takes_devices);

  // The study and the evaluation every condition starts from.
  const nameInput = h('input', { type: 'text', name: 'name', value: limits.name.default, maxlength: 100, autocomplete: 'off' });
  fields.name = field('Name', nameInput, { name: 'name', hint: 'Shown in the report; letters, digits, spaces and _.,=+-.' });
  const userSelect = h('select', { name: 'user' }, studyUsers.map((user) => userOption(user, tasks)));
  fields.user = field('Trained user', userSelect, { name: 'user', hint: 'A user shipped with simuser, or one of your succeeded training jobs.' });
  const chosenUser = () => studyUsers.find((user) => user.id === userSelect.value);
  const userTask = () => findTask(tasks, taskOf(chosenUser())) ?? deviceTask;
  const episodes = schemaInput(limits.episodes, 'episodes', 1);
  fields.episodes = field('Episodes of each condition', episodes, {
    name: 'episodes',
    hint: 'Every condition runs the same episode seeds, so that trial k of episode e is matched across conditions.',
  });
  const rate = schemaInput(limits.rate_hz, 'rate_hz', 10);
  rate.placeholder = 'training rate';
  fields.rate_hz = field('Control rate (Hz)', rate, { name: 'rate_hz', hint: 'How often the policy acts. Empty: the user’s training rate.' });
  const seed = schemaInput(limits.seed, 'seed', 1);
  fields.seed = field('Seed', seed, { name: 'seed' });

  const deviceSelect = h('select', { name: 'device' },
    devices.map((device) => h('option', { value: device.id }, `${device.name} (${device.filename})`)));
  fields.device = field('Device', deviceSelect, { name: 'device', hint: 'Its sites whose names start with "target" are the targets.' });
  Object.assign(fields, placementFields(deviceTask));
  const selectedDevice = () => devices.find((device) => device.id === deviceSelect.value);
  const basePlacement = () => ({ position_m: fields.position_m.values(), euler_deg: fields.euler_deg.values() });

  // The user's task parameters, from their trained values; those changed apply to every condition.
  const paramsGrid = h('div', { class: 'grid' });
  const paramsSet = h('fieldset', { dataset: { testid: 'task-params' } }, h('legend', {}, 'Task parameters'), paramsGrid);
  let paramInputs = [];

  // The plan: a grid of values, or listed conditions.
  const modeRadios = ['grid', 'listed'].map((mode) =>
    h('input', { type: 'radio', name: 'plan', value: mode, id: `plan-${mode}`, checked: mode === 'grid' }));
  const modeLabels = { grid: 'A grid: every combination of the values below', listed: 'Listed conditions, each with its own placement' };
  const mode = () => modeRadios.find((radio) => radio.checked).value;

  const gridInputs = PLACEMENT_AXES.map(([axis, label]) => {
    const input = h('input', { type: 'text', name: axis, inputmode: 'decimal', autocomplete: 'off', placeholder: 'e.g. 0.45, 0.55' });
    fields[axis] = field(`${label}: values`, input, { name: axis });
    return [axis, input];
  });
  const taskAxisSelect = h('select', { name: 'task_axis' });
  const taskAxisValues = h('input', { type: 'text', name: 'task_axis_values', inputmode: 'decimal', autocomplete: 'off' });
  fields.task_axis = field('Values', taskAxisValues, { name: 'task_axis' });
  const gridSection = h('div', { dataset: { testid: 'grid' } },
    h('p', { class: 'hint' }, `Comma-separated values per axis, at most ${limits.gridAxes} axes; an empty axis keeps the base placement’s value.`),
    h('div', { class: 'grid' }, PLACEMENT_AXES.map(([axis]) => fields[axis])),
    h('div', { class: 'grid' }, field('Task parameter axis', taskAxisSelect), fields.task_axis));

  const rowsBody = h('tbody');
  const rows = [];
  const listedSection = h('div', { dataset: { testid: 'listed' } },
    h('p', { class: 'hint' }, 'An empty cell keeps the base placement’s value.'),
    h('div', { class: 'table-scroll' }, h('table', { class: 'conditions-form' },
      h('thead', {}, h('tr', {},
        h('th', { scope: 'col' }, 'Name'),
        PLACEMENT_VECTORS.flatMap(([, axes, unit]) => axes.map((axis) => h('th', { scope: 'col' }, `${axis} (${unit})`))),
        h('th', { scope: 'col' }, h('span', { class: 'visually-hidden' }, 'Remove')))),
      rowsBody)),
    h('div', { class: 'actions' }, h('button', { type: 'button', onclick: () => addRow() }, 'Add a condition')));

  const count = h('p', { class: 'plan-count', role: 'status', dataset: { testid: 'condition-count' } });
  const planError = h('p', { class: 'field-error', hidden: true });
  fields.plan = h('fieldset', { class: 'plan' },
    h('legend', {}, 'Conditions'),
    modeRadios.map((radio) => h('div', { class: 'choice' }, radio, h('label', { for: radio.id }, modeLabels[radio.value]))),
    gridSection, listedSection, count, planError);
  fields.plan.showError = (message) => {
    planError.textContent = message ?? '';
    planError.hidden = !message;
  };
  fields.plan.focus = () => modeRadios.find((radio) => radio.checked).focus();

  /** The grid as typed: {grid: axis → values (the axes with values), errors: field → message}. */
  const gridPlan = () => {
    const grid = {};
    const errors = {};
    const typed = [...gridInputs, [taskAxisSelect.value && `${TASK_PARAMETER_AXIS}${taskAxisSelect.value}`, taskAxisValues]];
    for (const [axis, input] of typed) {
      const name = input === taskAxisValues ? 'task_axis' : axis;
      const { values, error } = parseValues(input.value);
      if (error) errors[name] = error;
      else if (values.length && !axis) errors.task_axis = 'choose the task parameter these values are for';
      else if (values.length) grid[axis] = values;
    }
    return { grid, errors };
  };

  /** A listed condition's row: its name and the placement it changes ({condition(base)}, showError). */
  function addRow() {
    const number = rows.length + 1;
    const name = h('input', { type: 'text', value: `condition ${number}`, maxlength: 100, autocomplete: 'off', class: 'name' });
    const inputs = PLACEMENT_VECTORS.map(([, axes, unit, step]) =>
      axes.map((axis) => numberInput('', { step, class: 'short', 'aria-label': `Condition ${number}: ${axis} (${unit})`, placeholder: 'base' })));
    const errorNode = h('p', { class: 'field-error', id: uniqueId('row-error'), hidden: true });
    const row = h('tr', { dataset: { condition: String(number) } },
      h('td', {}, name, errorNode),
      inputs.flat().map((input) => h('td', {}, input)),
      h('td', {}, h('button', { type: 'button', 'aria-label': 'Remove this condition', onclick: () => removeRow(row) }, 'Remove')));
    name.setAttribute('aria-label', `Condition ${number}: name`);
    name.setAttribute('aria-describedby', errorNode.id);
    row.condition = (base) => {
      const condition = { name: name.value.trim() };
      const changed = PLACEMENT_VECTORS.filter((_, index) => inputs[index].some((input) => input.value.trim() !== ''));
      if (changed.length) {
        condition.device = Object.fromEntries(PLACEMENT_VECTORS.map(([vector], index) => [vector,
          inputs[index].map((input, axis) => (input.value.trim() === '' ? base[vector][axis] : input.valueAsNumber))]));
      }
      return condition;
    };
    row.showError = (message) => {
      errorNode.textContent = message ?? '';
      errorNode.hidden = !message;
      if (message) name.setAttribute('aria-invalid', 'true');
      else name.removeAttribute('aria-invalid');
    };
    rows.push(row);
    rowsBody.append(row);
    updateCount();
    return row;
  }
  function removeRow(row) {
    rows.splice(rows.indexOf(row), 1);
    row.remove();
    updateCount();
  }
  const rowFields = () => Object.fromEntries(rows.map((row, index) => [`conditions.${index}`, row]));

  function updateCount() {
    const grid = mode() === 'grid' ? gridPlan() : { grid: {}, errors: {} };
    const listed = mode() === 'listed' ? rows.length : 0;
    const problem = Object.values(grid.errors)[0];
    const conditions = conditionCount(listed, grid.grid);
    const total = conditions * episodes.valueAsNumber;
    count.textContent = problem
      ? `The grid cannot be counted yet: ${problem}.`
      : `This plan gives ${plural(conditions, 'condition')}${Number.isFinite(total) && conditions ? `, ${plural(total, 'episode')} in all` : ''}.`;
    count.dataset.conditions = problem ? '' : String(conditions);
  }
  const syncMode = () => {
    gridSection.hidden = mode() !== 'grid';
    listedSection.hidden = mode() !== 'listed';
    updateCount();
  };
  const syncUser = () => {
    for (const { name } of paramInputs) delete fields[name];
    paramInputs = parameterInputs(userTask().job_parameters, chosenUser()?.config?.task_params);
    for (const { name, field: node } of paramInputs) fields[name] = node;
    replace(paramsGrid, paramInputs.map(({ field: node }) => node));
    paramsSet.hidden = !paramInputs.length;
    const chosenAxis = taskAxisSelect.value;
    replace(taskAxisSelect, h('option', { value: '' }, 'None'),
      parameterFields(userTask().job_parameters).map((spec) => h('option', { value: spec.name, selected: spec.name === chosenAxis }, spec.label)));
  };
  for (const radio of modeRadios) radio.addEventListener('change', syncMode);
  for (const node of [gridSection, listedSection, episodes]) node.addEventListener('input', updateCount);
  taskAxisSelect.addEventListener('change', updateCount);
  userSelect.addEventListener('change', syncUser);
  for (let index = 0; index < FIRST_CONDITIONS; index += 1) addRow();
  syncUser();
  syncMode();
  if (!studyUsers.length) fields.user.showError('No trained user of a task that takes devices: the server ships none and you have no such training.');

  // The power estimate: episodes per condition to detect a difference, from a pilot evaluation's spread.
  const pilotSelect = h('select', { name: 'pilot' },
    h('option', { value: '' }, pilots.length ? 'Choose a succeeded evaluation' : 'No succeeded evaluation yet'),
    pilots.map((job) => h('option', { value: job.id }, jobLabel(job))));
  const difference = numberInput(DEFAULT_DIFFERENCE_MS, { name: 'difference_ms', step: 1, ...boundsOf(limits.difference_ms) });
  const estimate = h('div', { class: 'estimate', role: 'status', dataset: { testid: 'power' } });
  const estimateButton = actionButton('Estimate the episodes', async () => {
    if (!pilotSelect.value) {
      replace(estimate, h('p', { class: 'error' }, 'Choose the pilot evaluation first.'));
      return;
    }
    replace(estimate, h('p', { class: 'muted' }, 'Estimating…'));
    try {
      const answer = await api.power({ pilot: pilotSelect.value, difference_ms: difference.valueAsNumber });
      const use = h('button', { type: 'button', onclick: () => {
        episodes.value = String(answer.episodes);
        episodes.dispatchEvent(new Event('input', { bubbles: true }));
        notice(`Each condition runs ${plural(answer.episodes, 'episode')}.`);
      } }, `Use ${plural(answer.episodes, 'episode')}`);
      replace(estimate, h('p', { class: 'sentence', dataset: { episodes: String(answer.episodes) } }, answer.sentence), use);
    } catch (error) {
      replace(estimate, h('p', { class: 'error', dataset: { testid: 'power-error' } }, `No estimate: ${error.message}`));
    }
  });
  const powerSet = h('fieldset', { class: 'power' },
    h('legend', {}, 'How many episodes? (power estimate)'),
    h('p', { class: 'hint' }, 'From the spread of a pilot evaluation’s episodes: the episodes each condition needs for a paired t-test to detect the difference in mean trial time.'),
    h('div', { class: 'grid two' },
      field('Pilot evaluation', pilotSelect),
      field('Difference to detect (ms)', difference)),
    h('div', { class: 'actions' }, estimateButton),
    estimate);

  /** The request body as the form stands, and what the grid's text fields hold that is not a number list. */
  const build = () => {
    const study = { name: nameInput.value.trim(), user: userSelect.value, episodes: episodes.valueAsNumber, seed: seed.valueAsNumber };
    // Empty: the user's training rate (the API's default).
    if (rate.value.trim() !== '') study.rate_hz = rate.valueAsNumber;
    const changed = parameterValues(paramInputs, { changedOnly: true });
    if (Object.keys(changed).length) study.task_params = changed;
    const base = basePlacement();
    study.device = { id: deviceSelect.value, ...base };
    if (mode() === 'listed') return { study: { ...study, conditions: rows.map((row) => row.condition(base)) }, unparsed: {} };
    const { grid, errors } = gridPlan();
    return { study: { ...study, grid }, unparsed: errors };
  };

  const submit = h('button', { type: 'submit', class: 'primary' }, 'Start the study');
  const form = h('form', { class: 'card study-form', novalidate: true });
  const formError = submitWhenValid(form, {
    fields: () => ({ ...fields, ...rowFields() }),
    button: submit,
    lead: 'The API did not take the study:',
    prepare: () => {
      const { study, unparsed } = build();
      const { target_sites: sites, ...errors } = validateStudy(study, {
        taskInfo: userTask(),
        limits,
        trainedParams: chosenUser()?.config?.task_params ?? {},
        deviceSites: selectedDevice()?.summary.sites ?? null,
      });
      // The form takes a device's target* sites: a device without any is the device's problem.
      if (sites) errors.device ??= sites;
      const send = async () => {
        const submitted = await api.submitStudy(study);
        notice(`Study ${submitted.name} (${shortId(submitted.id)}) queued: ${plural(submitted.conditions.length, 'condition')}.`);
        navigate(`/studies/${submitted.id}`);
      };
      return { errors: { ...errors, ...unparsed }, send };
    },
  });
  form.append(
    h('fieldset', {}, h('legend', {}, 'Study'), fields.name, fields.user,
      h('div', { class: 'grid' }, fields.episodes, fields.rate_hz, fields.seed)),
    h('fieldset', {}, h('legend', {}, 'Device and its base placement'), fields.device, fields.position_m, fields.euler_deg),
    paramsSet, fields.plan, powerSet, formError,
    h('div', { class: 'actions' }, submit));
  return form;
}
