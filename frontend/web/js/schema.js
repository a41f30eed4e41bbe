// Reading what the API declares, so that the form restates none of it: the tasks (GET /api/v1/tasks: each task's
// config and the parameters a job may set, as JSON Schema derived from the config in sim) and the request bodies'
// own bounds (/openapi.json). Pure functions.

/** The variant whose targets are a device's sites: it needs a device (as the API's EvaluateTaskIn says). */
export const DEVICE_VARIANT = 'device';
/**
 * Sites so named are a device's targets when none are ticked. The tasks' declarations carry it only in the prose
 * of target_sites' description, so the form writes it here once (the API in backend/services/jobs.py, the task in
 * sim/tasks/pointing.py; a test holds those two together).
 */
export const TARGET_SITE_PREFIX = 'target';
/** Where each placement field of an evaluation's device lands in the task's config (as the API converts it). */
export const PLACEMENT_PARAMETERS = Object.freeze({ position_m: 'device_position_m', euler_deg: 'device_euler_deg' });

/** Units by the suffix of a parameter's name (the project names units so: dwell_time_s, target_radius_m). */
const UNITS = Object.freeze({ m: 'm', s: 's', hz: 'Hz', deg: '°', rad: 'rad', kg: 'kg', n: 'N' });
/** Fields so named bound one range (target_radius_min_m, target_radius_max_m); the tasks refuse them crossed. */
const RANGE_LOW = /(^|_)min(_|$)/;

const isNumber = (value) => typeof value === 'number' && Number.isFinite(value);

/** A parameter's unit, from its name's last part ('' when it has none). */
export function unitOf(name) {
  return UNITS[name.split('_').at(-1)] ?? '';
}

/** A parameter's name in words, without its unit: 'target_radius_min_m' → 'target radius min'. */
export function wordsOf(name) {
  const parts = name.split('_');
  return (unitOf(name) ? parts.slice(0, -1) : parts).join(' ');
}

/** A form label for a parameter: 'dwell_time_s' → 'Dwell time (s)'. */
/** A docstring as plain text: without reStructuredText's double backquotes. */
export const plainText = (text) => (text ?? '').replaceAll('``', '');

export function labelOf(name) {
  const words = wordsOf(name);
  const unit = unitOf(name);
  return `${words.charAt(0).toUpperCase()}${words.slice(1)}${unit ? ` (${unit})` : ''}`;
}

/** The properties of an object schema. */
export function propertiesOf(schema) {
  return schema?.properties ?? {};
}

/** The default of every property of an object schema that has one. */
export function defaultsOf(schema) {
  return Object.fromEntries(
    Object.entries(propertiesOf(schema)).filter(([, item]) => 'default' in item).map(([name, item]) => [name, item.default]));
}

/** Lowest and highest value of a number schema, for an input's min and max (an open end as its bound). */
export function boundsOf(schema) {
  return { min: schema.minimum ?? schema.exclusiveMinimum, max: schema.maximum ?? schema.exclusiveMaximum };
}

function inRange(value, schema) {
  return !(
    (schema.minimum !== undefined && value < schema.minimum) ||
    (schema.exclusiveMinimum !== undefined && value <= schema.exclusiveMinimum) ||
    (schema.maximum !== undefined && value > schema.maximum) ||
    (schema.exclusiveMaximum !== undefined && value >= schema.exclusiveMaximum)
  );
}

/** A number schema's range in words: 'from 1 to 1,000', 'more than 0 and at most 10 s'. */
export function rangeText(schema, unit = '') {
  const shown = (value) => (schema.type === 'integer' ? value.toLocaleString('en') : String(value));
  const suffix = unit ? ` ${unit}` : '';
  if (schema.minimum !== undefined && schema.maximum !== undefined) {
    return `from ${shown(schema.minimum)} to ${shown(schema.maximum)}${suffix}`;
  }
  const ends = [];
  if (schema.minimum !== undefined) ends.push(`at least ${shown(schema.minimum)}`);
  if (schema.exclusiveMinimum !== undefined) ends.push(`more than ${shown(schema.exclusiveMinimum)}`);
  if (schema.maximum !== undefined) ends.push(`at most ${shown(schema.maximum)}`);
  if (schema.exclusiveMaximum !== undefined) ends.push(`less than ${shown(schema.exclusiveMaximum)}`);
  return `${ends.join(' and ')}${suffix}`;
}

/** What is wrong with `value` by the JSON Schema `schema` (the keywords the API's schemas use), or null. */
export function problemOf(value, schema) {
  if (!schema) return null;
  if (schema.anyOf) {
    if (schema.anyOf.some((option) => problemOf(value, option) === null)) return null;
    return problemOf(value, schema.anyOf.find((option) => option.type !== 'null') ?? schema.anyOf[0]);
  }
  if (schema.enum) return schema.enum.includes(value) ? null : `must be one of ${schema.enum.join(', ')}`;
  switch (schema.type) {
    case 'integer':
    case 'number':
      if (!isNumber(value)) return schema.type === 'integer' ? 'enter a whole number' : 'enter a number';
      if (schema.type === 'integer' && !Number.isInteger(value)) return 'must be a whole number';
      return inRange(value, schema) ? null : `must be ${rangeText(schema)}`;
    case 'string':
      return typeof value === 'string' ? null : 'enter text';
    case 'boolean':
      return typeof value === 'boolean' ? null : 'must be true or false';
    case 'null':
      return value === null ? null : 'must be empty';
    case 'array': {
      if (!Array.isArray(value)) return 'enter a list';
      if (schema.minItems !== undefined && value.length < schema.minItems) return `needs at least ${schema.minItems}`;
      if (schema.maxItems !== undefined && value.length > schema.maxItems) return `takes at most ${schema.maxItems}`;
      const wrong = value.map((item) => problemOf(item, schema.items)).find(Boolean);
      return wrong ? `each ${wrong}` : null;
    }
    default:
      return null;
  }
}

/** The ranges among an object schema's properties: [low, high] for each *_min* field with its *_max* field. */
export function rangePairs(schema) {
  const names = Object.keys(propertiesOf(schema));
  return names
    .filter((name) => RANGE_LOW.test(name))
    .map((low) => [low, low.replace(RANGE_LOW, '$1max$2')])
    .filter(([, high]) => names.includes(high));
}

/** A step for a number input: a tenth of the default's order of magnitude (whole numbers step by 1). */
function stepOf(schema) {
  if (schema.type === 'integer') return 1;
  const { min, max } = boundsOf(schema);
  const scale = Math.abs(schema.default ?? 0) || (isNumber(max - min) ? (max - min) / 10 : 1);
  return 10 ** (Math.floor(Math.log10(scale)) - 1);
}

/**
 * The form's inputs for the numeric properties of an object schema, in its order: name, label, hint (the
 * description and the range), default, and min, max and step for the input.
 */
export function parameterFields(schema) {
  return Object.entries(propertiesOf(schema))
    .filter(([, item]) => item.type === 'number' || item.type === 'integer')
    .map(([name, item]) => {
      const range = rangeText(item, unitOf(name));
      const hint = [plainText(item.description), `${range.charAt(0).toUpperCase()}${range.slice(1)}.`].filter(Boolean).join(' ');
      return { name, label: labelOf(name), hint, value: item.default, ...boundsOf(item), step: stepOf(item) };
    });
}

/** The task named `name` in GET /api/v1/tasks' list, or undefined. */
export function findTask(tasks, name) {
  return tasks.find((task) => task.name === name);
}

/** The variants a training's task_params may name: all but the device's, which takes a device by path. */
export function trainingVariants(task) {
  return task.variants.filter((variant) => variant !== DEVICE_VARIANT);
}

/** The schema of a device placement field ('position_m', 'euler_deg') in `task`'s config. */
export function placementSchema(task, field) {
  return propertiesOf(task.parameters)[PLACEMENT_PARAMETERS[field]];
}

/** Where a device sits when the evaluation says nothing: the task's defaults. */
export function defaultPlacement(task) {
  return Object.fromEntries(Object.keys(PLACEMENT_PARAMETERS).map((field) => [field, placementSchema(task, field).default]));
}

/**
 * The evaluation body's own bounds, from the API's OpenAPI document: episodes, rate_hz and seed (with their
 * defaults), and the count of target sites. `body` names the request's schema: a study's (StudyIn) starts every
 * condition from such an evaluation, with its own defaults.
 */
export function requestLimits(openapi, body = 'EvaluateTaskIn') {
  const { [body]: request, DevicePlacementIn } = openapi.components.schemas;
  const { episodes, rate_hz, seed } = request.properties;
  const sites = DevicePlacementIn.properties.target_sites;
  return { episodes, rate_hz: valueSchema(rate_hz), seed, target_sites: valueSchema(sites) };
}

/**
 * A study's bounds beside its evaluation's (`requestLimits`): its name's and its conditions' names' pattern, how
 * many conditions it may list and grid axes it may sweep, and the power estimate's query parameters.
 */
export function studyLimits(openapi) {
  const { StudyIn, StudyConditionIn } = openapi.components.schemas;
  const power = openapi.paths['/api/v1/studies/power'].get.parameters;
  const query = (name) => power.find((parameter) => parameter.name === name).schema;
  return {
    ...requestLimits(openapi, 'StudyIn'),
    name: StudyIn.properties.name,
    conditionName: StudyConditionIn.properties.name,
    conditions: valueSchema(StudyIn.properties.conditions),
    gridAxes: valueSchema(StudyIn.properties.grid).maxProperties,
    difference_ms: query('difference_ms'),
  };
}

/** What a nullable property takes when set (its `anyOf` option that is not null); its default, null, means unset. */
function valueSchema(schema) {
  const option = schema.anyOf?.find((item) => item.type !== 'null');
  return option ? { ...option, default: schema.default ?? null } : schema;
}
