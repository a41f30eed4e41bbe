// Client-side checks that give the API's verdicts, so that a form says what is wrong before it is sent: against the
// evaluated user's task as GET /api/v1/tasks declares it, and the request's own bounds from /openapi.json (see
// schema.js). The API checks again and its answer is shown as well.
// Pure functions: each takes what the form would send and returns {field: message} for what is wrong.

import {
  DEVICE_VARIANT,
  TARGET_SITE_PREFIX,
  defaultsOf,
  placementSchema,
  problemOf,
  propertiesOf,
  rangePairs,
  rangeText,
  trainingVariants,
  unitOf,
  wordsOf,
} from './schema.js';
import { conditionCount } from './study.js';

/** The largest upload the API takes by default (MAX_UPLOAD_BYTES may lower it; the API then says so). */
const MAX_UPLOAD_BYTES = 50 * 1024 * 1024;
const DEVICE_FILE_SUFFIXES = Object.freeze(['.xml', '.zip']);

const SHIPPED_USER = /^shipped:[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$/;
// Canonical ids only: the form offers ids from the API's own lists.
const UUID = /^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$/i;
const SITE_NAME = /^[^\x00-\x1f]{1,200}$/;
/** What the pattern of a study's and a condition's name (StudyIn's) allows, in words. */
const NAME_RULE = 'use 1 to 100 letters, digits, spaces or _.,=+-, starting with a letter or digit';

const isNumber = (value) => typeof value === 'number' && Number.isFinite(value);

function collect(checks) {
  const errors = {};
  for (const [name, message] of Object.entries(checks)) if (message) errors[name] = message;
  return errors;
}

function isUuid(value) {
  return typeof value === 'string' && UUID.test(value);
}

const given = (value) => value !== undefined && value !== null;

/**
 * Parameters against an object schema: each by its own schema, unknown ones named, and every range
 * (*_min* ≤ *_max*) in order once merged over `base`, where `params` sets one of its ends.
 */
function checkParams(params, schema, base) {
  const properties = propertiesOf(schema);
  const errors = {};
  for (const [name, value] of Object.entries(params)) {
    const problem = name in properties ? problemOf(value, properties[name]) : `is not a parameter to set here; those are: ${Object.keys(properties).join(', ')}`;
    if (problem) errors[name] = problem;
  }
  const merged = { ...base, ...params };
  for (const [low, high] of rangePairs(schema)) {
    if (errors[low] || errors[high] || !(low in params || high in params)) continue;
    if (isNumber(merged[low]) && isNumber(merged[high]) && merged[low] > merged[high]) {
      if (high in params) errors[high] = `must not be less than the ${wordsOf(low)} (${merged[low]})`;
      else errors[low] = `must not be more than the ${wordsOf(high)} (${merged[high]})`;
    }
  }
  return errors;
}

/**
 * The evaluation task: user, episodes, rate_hz, variant, seed, the optional device placement and task_params, by
 * `limits` (`requestLimits` of the API's OpenAPI document) and `taskInfo` (the evaluated user's task in
 * GET /api/v1/tasks; the user was trained with `trainedParams`). With `deviceSites` (the chosen device's sites)
 * its target sites are checked against them.
 */
export function validateEvaluateTask(task, { taskInfo, limits, trainedParams = {}, deviceSites = null }) {
  const known = new Set(['user', 'episodes', 'rate_hz', 'variant', 'seed', 'device', 'task_params']);
  const unknown = Object.keys(task).filter((key) => !known.has(key));
  const errors = collect({
    user:
      typeof task.user === 'string' && (SHIPPED_USER.test(task.user) || isUuid(task.user))
        ? null
        : "choose a trained user ('shipped:<name>' or one of your training jobs)",
    episodes: 'episodes' in task ? problemOf(task.episodes, limits.episodes) : null,
    // Unset or null: the user's training rate.
    rate_hz: given(task.rate_hz) ? problemOf(task.rate_hz, limits.rate_hz) : null,
    seed: 'seed' in task ? problemOf(task.seed, limits.seed) : null,
    variant:
      !given(task.variant) || taskInfo.variants.includes(task.variant)
        ? null
        : taskInfo.variants.length
          ? `must be one of ${taskInfo.variants.join(', ')}`
          : `a ${taskInfo.name} user has no variants`,
  });
  if (unknown.length) errors.task = `unknown field(s): ${unknown.join(', ')}`;
  if (given(task.device)) {
    if (!taskInfo.takes_devices) errors.device = `a ${taskInfo.name} user is evaluated without a device`;
    else Object.assign(errors, validateDevicePlacement(task.device, {
      taskInfo,
      limits,
      sites: deviceSites,
      pointsAtSites: !given(task.variant) || task.variant === DEVICE_VARIANT,
    }));
  } else if (task.variant === DEVICE_VARIANT) errors.variant = "the device's target sites need a device: choose one";
  const params = task.task_params ?? {};
  if (Object.keys(params).length && !Object.keys(propertiesOf(taskInfo.job_parameters)).length) {
    errors.task_params = `a ${taskInfo.name} user takes no task parameters`;
  } else {
    Object.assign(errors, checkParams(params, taskInfo.job_parameters, { ...defaultsOf(taskInfo.parameters), ...trainedParams }));
  }
  return errors;
}

function vector3(value, schema, unit) {
  if (!Array.isArray(value) || value.length !== 3 || !value.every(isNumber)) return 'enter three numbers';
  return value.every((item) => problemOf(item, schema.items) === null) ? null : `each must be ${rangeText(schema.items, unit)}`;
}

/**
 * The device of an evaluation: {id, position_m, euler_deg, target_sites}, within the bounds of `taskInfo`'s
 * config and `limits`. With `sites` (the device's, from its summary) the target sites are checked against them,
 * as the API does when the targets are the device's.
 */
export function validateDevicePlacement(device, { taskInfo, limits, sites = null, pointsAtSites = true }) {
  const known = new Set(['id', 'position_m', 'euler_deg', 'target_sites']);
  const unknown = Object.keys(device).filter((key) => !known.has(key));
  const placed = (field) => (given(device[field]) ? vector3(device[field], placementSchema(taskInfo, field), unitOf(field)) : null);
  const errors = collect({
    device: isUuid(device.id) ? (unknown.length ? `unknown field(s): ${unknown.join(', ')}` : null) : 'choose one of your devices',
    position_m: placed('position_m'),
    euler_deg: placed('euler_deg'),
  });
  const targets = device.target_sites;
  const { minItems: fewest, maxItems: most } = limits.target_sites;
  if (given(targets)) {
    if (!Array.isArray(targets) || targets.length < fewest) errors.target_sites = 'tick at least one site as a target';
    else if (targets.length > most) errors.target_sites = `tick at most ${most} sites`;
    else if (!targets.every((name) => typeof name === 'string' && SITE_NAME.test(name))) {
      errors.target_sites = 'site names are 1 to 200 characters without control characters';
    } else if (sites && pointsAtSites) {
      const missing = targets.filter((name) => !sites.includes(name));
      if (missing.length) errors.target_sites = `the device has no site ${missing.join(', ')}`;
    }
  } else if (sites && pointsAtSites && !sites.some((name) => name.startsWith(TARGET_SITE_PREFIX))) {
    errors.target_sites = `no site's name starts with "${TARGET_SITE_PREFIX}": tick the sites to point at`;
  }
  return errors;
}

/**
 * A training's task parameters, by the config of `taskInfo` (GET /api/v1/tasks): each within its schema, ranges
 * in order, and a variant a training can take (not the device's: a training names no device).
 */
export function validateTaskParams(params, taskInfo) {
  const { variant, ...others } = params;
  const allowed = trainingVariants(taskInfo);
  const errors = checkParams(others, taskInfo.parameters, defaultsOf(taskInfo.parameters));
  if (variant !== undefined && !allowed.includes(variant)) errors.variant = `must be one of ${allowed.join(', ')}`;
  return errors;
}

/** A training task as the form builds it: task, task_params and training.total_steps, for the task `taskInfo`. */
export function validateTrainTask(task, { taskInfo }) {
  const errors = validateTaskParams(task.task_params ?? {}, taskInfo);
  const steps = task.training?.total_steps;
  const stepsError = steps === undefined ? null : problemOf(steps, { type: 'integer', minimum: 1 });
  if (stepsError) errors.total_steps = stepsError;
  if (task.task !== undefined && task.task !== taskInfo.name) errors.task = `the form trains ${taskInfo.name} users only`;
  return errors;
}

/** A file picked for upload, before it is sent: its type by name, and the size limit. */
export function validateDeviceFile(file) {
  const name = file.name.toLowerCase();
  if (!DEVICE_FILE_SUFFIXES.some((suffix) => name.endsWith(suffix))) {
    return `${file.name} is neither an MJCF .xml file nor a .zip of the model folder`;
  }
  if (file.size === 0) return `${file.name} is empty`;
  if (file.size > MAX_UPLOAD_BYTES) return `${file.name} is larger than the upload limit of 50 MiB`;
  return null;
}

/**
 * A design study as the form builds it: the evaluation every condition starts from (checked as
 * `validateEvaluateTask` checks one, with `limits` from `studyLimits`), its name, its listed conditions (names
 * unique, placements in bounds) and grid (at most `limits.gridAxes` axes), and at least two conditions in all.
 * Errors of listed condition i are under `conditions.i`; the count's under `plan`.
 */
export function validateStudy(study, { taskInfo, limits, trainedParams = {}, deviceSites = null }) {
  const { name, conditions = [], grid = {}, baseline, ...evaluation } = study;
  const errors = validateEvaluateTask(evaluation, { taskInfo, limits, trainedParams, deviceSites });
  const namePattern = (schema) => new RegExp(schema.pattern);
  if (typeof name !== 'string' || !namePattern(limits.name).test(name)) errors.name = NAME_RULE;
  const names = conditions.map((condition) => condition.name);
  conditions.forEach((condition, index) => {
    const placed = given(condition.device) ? validateDevicePlacement({ id: study.device?.id, ...condition.device }, { taskInfo, limits }) : {};
    const problem = !namePattern(limits.conditionName).test(condition.name ?? '')
      ? `name: ${NAME_RULE}`
      : names.indexOf(condition.name) !== index
        ? `name: another condition is named ${condition.name}`
        : Object.entries(placed).map(([where, message]) => `${where}: ${message}`)[0];
    if (problem) errors[`conditions.${index}`] = problem;
  });
  if (given(baseline) && !names.includes(baseline)) errors.baseline = 'must be one of the listed conditions';
  const axes = Object.keys(grid).length;
  if (axes > limits.gridAxes) errors.plan = `a grid sweeps at most ${limits.gridAxes} axes; this one sweeps ${axes}`;
  else if (conditionCount(conditions.length, grid) < 2) {
    errors.plan = 'a study compares at least two conditions: list two, or give a grid axis two values';
  }
  return errors;
}
