// Pieces of the forms that start work (new job, new study): number inputs by the API's schemas, a device's
// placement, the trained users and task parameters to choose, and errors shown by the fields they concern.

import { detailLines } from './api.js';
import { field, h, replace, uniqueId } from './dom.js';
import { shortId } from './format.js';
import { boundsOf, defaultPlacement, findTask, parameterFields, placementSchema, plainText } from './schema.js';
import { DEFAULT_TASK, taskOf } from './users.js';

export { DEFAULT_TASK, taskOf };

export function numberInput(value, attributes = {}) {
  return h('input', { type: 'number', inputmode: 'decimal', value: String(value ?? ''), ...attributes });
}

/** A number input for a property of the API's schemas: its default, its bounds and a step of 1 or `step`. */
export function schemaInput(schema, name, step) {
  return numberInput(schema.default, { name, step: schema.type === 'integer' ? 1 : step, ...boundsOf(schema) });
}

/** A declaration's description without its reStructuredText quotes. */
export { plainText };

/** A trained user as an option: shipped, or a training of this account; a user of another task says which. */
export function userOption(user, tasks) {
  const label = user.source === 'shipped' ? `Shipped: ${user.name}` : `Training ${shortId(user.id)} (${(user.config?.training?.total_steps ?? 0).toLocaleString('en')} steps)`;
  const title = findTask(tasks, taskOf(user))?.title ?? taskOf(user);
  const named = taskOf(user) === DEFAULT_TASK ? label : `${label} — ${title} task`;
  return h('option', { value: user.id }, `${named} · ${user.perception === 'vision' ? 'sees its target' : 'reads the target’s coordinates'}`);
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

/**
 * The device's position and orientation as `deviceTask` (the task that takes devices) declares them: its defaults,
 * bounds and descriptions. {position_m, euler_deg}, each a fieldset with `values()`.
 */
export function placementFields(deviceTask) {
  const placement0 = defaultPlacement(deviceTask);
  const placementHint = (name) => `${plainText(placementSchema(deviceTask, name).description)} Default: ${placement0[name].join(', ')}.`;
  return {
    position_m: vectorField('Position of the device’s origin (m)', placement0.position_m, ['forward (x)', 'left (y)', 'up (z)'], {
      hint: placementHint('position_m'), step: 0.01, ...boundsOf(placementSchema(deviceTask, 'position_m').items),
    }),
    euler_deg: vectorField('Orientation (MJCF euler angles, degrees)', placement0.euler_deg, ['about x', 'about y', 'about z'], {
      hint: placementHint('euler_deg'), step: 1, ...boundsOf(placementSchema(deviceTask, 'euler_deg').items),
    }),
  };
}

/**
 * A field per job parameter of a task (its JSON Schema `jobParameters`), starting at `values` (a trained user's)
 * or else the declared default: [{name, input, initial, field}].
 */
export function parameterInputs(jobParameters, values) {
  return parameterFields(jobParameters).map((spec) => {
    const initial = values?.[spec.name] ?? spec.value;
    const input = numberInput(initial, { name: spec.name, min: spec.min, max: spec.max, step: spec.step });
    return { name: spec.name, input, initial, field: field(spec.label, input, { name: spec.name, hint: spec.hint }) };
  });
}

/** The parameters' values as entered; with `changedOnly`, those that differ from where they started. */
export function parameterValues(inputs, { changedOnly = false } = {}) {
  return Object.fromEntries(inputs
    .filter(({ input, initial }) => !changedOnly || input.valueAsNumber !== initial)
    .map(({ name, input }) => [name, input.valueAsNumber]));
}

/**
 * Show `errors` ({name: message}) by the fields (`fields`: name → a field or fieldset with showError) and clear the
 * others; focus the first visible field in error. {first, unplaced}: its name, and the errors no field shows.
 */
function showFieldErrors(fields, errors) {
  for (const [name, node] of Object.entries(fields)) node.showError?.(errors[name] ?? null);
  const first = Object.keys(fields).find((name) => errors[name] && !fields[name].closest('[hidden]'));
  if (first) {
    const node = fields[first];
    if (typeof node.focus === 'function' && node.tagName === 'FIELDSET') node.focus();
    else node.querySelector('input, select')?.focus();
  }
  const unplaced = Object.entries(errors).filter(([name]) => !fields[name]);
  return { first, unplaced };
}

/** The fields a 422's pydantic errors name, where the form has them: {name: message}. */
function apiFieldErrors(fields, error) {
  const named = {};
  for (const item of Array.isArray(error.detail) ? error.detail : []) {
    const name = [...(item.loc ?? [])].reverse().find((part) => typeof part === 'string' && fields[part]);
    if (name) named[name] = item.msg;
  }
  return named;
}

/** The form's own error box: `show(lead, lines)` says `lead`, then the lines (strings), one a line if several. */
function formErrorBox() {
  const box = h('div', { class: 'error', role: 'alert', hidden: true, dataset: { testid: 'form-error' } });
  box.show = (lead, lines) => {
    const listed = lines.length > 1 ? h('ul', {}, lines.map((line) => h('li', {}, line))) : lines;
    replace(box, lead && lines.length === 1 ? `${lead} ` : lead, listed);
    box.hidden = false;
  };
  return box;
}

/**
 * A form that is sent only when nothing is wrong with it. At each submit, `prepare()` gives {errors, send}: the
 * errors ({name: message}) are shown by the fields `fields()` names (those no field shows, in the form's error
 * box), else `send()` runs with `button` disabled; an API error then shows in the box after `lead` (the API's
 * detail as it says it, one line a problem) and by the fields it names. Returns the box, for the form to place.
 */
export function submitWhenValid(form, { fields, prepare, button, lead }) {
  const box = formErrorBox();
  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    box.hidden = true;
    const shown = fields();
    const { errors, send } = prepare();
    const { first, unplaced } = showFieldErrors(shown, errors);
    if (first || unplaced.length) {
      if (unplaced.length) box.show('', unplaced.map(([name, message]) => `${name}: ${message}`));
      return;
    }
    button.disabled = true;
    try {
      await send();
    } catch (error) {
      const lines = detailLines(error.detail);
      box.show(lead, lines.length ? lines : [error.message]);
      showFieldErrors(shown, apiFieldErrors(shown, error));
    } finally {
      button.disabled = false;
    }
  });
  return box;
}
