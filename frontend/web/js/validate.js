// Client-side checks that mirror the API's (backend/schemas.py, sim's PointingConfig), so that a form
// says what is wrong before it is sent. The API checks again and its answer is shown as well.
// Pure functions: each takes what the form would send and returns {field: message} for what is wrong.

/** EvaluateTaskIn's bounds. */
export const EVALUATE_LIMITS = Object.freeze({
  episodes: { min: 1, max: 1000 },
  rate_hz: { min: 20, max: 500 },
  seed: { min: 0, max: 2 ** 31 - 1 },
});
/** Target layouts of an evaluation; 'device' points at a device's sites and needs a device. */
export const VARIANTS = Object.freeze(['random', 'iso', 'device']);
/** Layouts a training's pointing task takes (PointingConfig.variant). */
export const TRAINING_VARIANTS = Object.freeze(['random', 'iso']);
/** DevicePlacementIn's bounds: metres from the shoulder per axis, degrees per axis, target sites. */
export const PLACEMENT_LIMITS = Object.freeze({
  position_m: { min: -2, max: 2 },
  euler_deg: { min: -360, max: 360 },
  target_sites: { min: 1, max: 100 },
});
export const DEFAULT_PLACEMENT = Object.freeze({ position_m: [0.55, -0.1, 0.0], euler_deg: [0, 0, 0] });
export const TARGET_SITE_PREFIX = 'target';
/** The largest upload the API takes by default (MAX_UPLOAD_BYTES may lower it; the API then says so). */
const MAX_UPLOAD_BYTES = 50 * 1024 * 1024;
const DEVICE_FILE_SUFFIXES = Object.freeze(['.xml', '.zip']);

const SHIPPED_USER = /^shipped:[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$/;
// Canonical ids only: the form offers ids from the API's own lists.
const UUID = /^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$/i;

const isNumber = (value) => typeof value === 'number' && Number.isFinite(value);

function integerIn(value, { min, max }) {
  if (!isNumber(value)) return 'enter a whole number';
  if (!Number.isInteger(value)) return 'must be a whole number';
  if (value < min || value > max) {
    const lowest = min.toLocaleString('en');
    return max === Number.MAX_SAFE_INTEGER ? `must be at least ${lowest}` : `must be from ${lowest} to ${max.toLocaleString('en')}`;
  }
  return null;
}

function numberIn(value, { min, max }) {
  if (!isNumber(value)) return 'enter a number';
  if (value < min || value > max) return `must be from ${min} to ${max}`;
  return null;
}

function collect(checks) {
  const errors = {};
  for (const [name, message] of Object.entries(checks)) if (message) errors[name] = message;
  return errors;
}

function isUuid(value) {
  return typeof value === 'string' && UUID.test(value);
}

/**
 * The evaluation task: user, episodes, rate_hz, variant, seed, and the optional device placement; with
 * `deviceSites` (the chosen device's sites) its target sites are checked against them.
 */
export function validateEvaluateTask(task, { deviceSites = null } = {}) {
  const known = new Set(['user', 'episodes', 'rate_hz', 'variant', 'seed', 'device']);
  const unknown = Object.keys(task).filter((key) => !known.has(key));
  const errors = collect({
    user:
      typeof task.user === 'string' && (SHIPPED_USER.test(task.user) || isUuid(task.user))
        ? null
        : "choose a trained user ('shipped:<name>' or one of your training jobs)",
    episodes: 'episodes' in task ? integerIn(task.episodes, EVALUATE_LIMITS.episodes) : null,
    rate_hz: 'rate_hz' in task ? numberIn(task.rate_hz, EVALUATE_LIMITS.rate_hz) : null,
    seed: 'seed' in task ? integerIn(task.seed, EVALUATE_LIMITS.seed) : null,
    variant:
      task.variant === undefined || task.variant === null || VARIANTS.includes(task.variant)
        ? null
        : `must be one of ${VARIANTS.join(', ')}`,
  });
  if (unknown.length) errors.task = `unknown field(s): ${unknown.join(', ')}`;
  const hasDevice = task.device !== undefined && task.device !== null;
  if (hasDevice) Object.assign(errors, validateDevicePlacement(task.device, {
      sites: deviceSites,
      pointsAtSites: task.variant == null || task.variant === 'device',
    }));
  else if (task.variant === 'device') errors.variant = "the device's target sites need a device: choose one";
  return errors;
}

function vector3(value, { min, max }, unit) {
  if (!Array.isArray(value) || value.length !== 3 || !value.every(isNumber)) return 'enter three numbers';
  return value.every((item) => item >= min && item <= max) ? null : `each must be from ${min} to ${max} ${unit}`;
}

const SITE_NAME = /^[^\x00-\x1f]{1,200}$/;

/**
 * The device of an evaluation: {id, position_m, euler_deg, target_sites}. With `sites` (the device's, from its
 * summary) the target sites are checked against them, as the API does when the targets are the device's.
 */
export function validateDevicePlacement(device, { sites = null, pointsAtSites = true } = {}) {
  const known = new Set(['id', 'position_m', 'euler_deg', 'target_sites']);
  const unknown = Object.keys(device).filter((key) => !known.has(key));
  const errors = collect({
    device: isUuid(device.id) ? (unknown.length ? `unknown field(s): ${unknown.join(', ')}` : null) : 'choose one of your devices',
    position_m: device.position_m === undefined ? null : vector3(device.position_m, PLACEMENT_LIMITS.position_m, 'm'),
    euler_deg: device.euler_deg === undefined ? null : vector3(device.euler_deg, PLACEMENT_LIMITS.euler_deg, '°'),
  });
  const targets = device.target_sites;
  const { min, max } = PLACEMENT_LIMITS.target_sites;
  if (targets !== undefined && targets !== null) {
    if (!Array.isArray(targets) || targets.length < min) errors.target_sites = 'tick at least one site as a target';
    else if (targets.length > max) errors.target_sites = `tick at most ${max} sites`;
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

/** PointingConfig's rules (sim/tasks/pointing.py) for the task parameters the form sets. */
export function validateTaskParams(params) {
  const errors = collect({
    variant:
      params.variant === undefined || TRAINING_VARIANTS.includes(params.variant)
        ? null
        : `must be one of ${TRAINING_VARIANTS.join(', ')}`,
    targets_per_episode:
      params.targets_per_episode === undefined ? null : integerIn(params.targets_per_episode, { min: 1, max: Number.MAX_SAFE_INTEGER }),
    target_radius_min_m: positive(params.target_radius_min_m),
    target_radius_max_m: positive(params.target_radius_max_m),
    dwell_time_s: positive(params.dwell_time_s),
    trial_timeout_s: positive(params.trial_timeout_s),
  });
  const { target_radius_min_m: low, target_radius_max_m: high } = params;
  if (!errors.target_radius_min_m && !errors.target_radius_max_m && isNumber(low) && isNumber(high) && low > high) {
    errors.target_radius_max_m = 'must not be smaller than the smallest radius';
  }
  return errors;
}

function positive(value) {
  if (value === undefined) return null;
  if (!isNumber(value)) return 'enter a number';
  return value > 0 ? null : 'must be more than 0';
}

/** A training task as the form builds it: task, task_params and training.total_steps. */
export function validateTrainTask(task) {
  const errors = validateTaskParams(task.task_params ?? {});
  const steps = task.training?.total_steps;
  const stepsError = steps === undefined ? null : integerIn(steps, { min: 1, max: Number.MAX_SAFE_INTEGER });
  if (stepsError) errors.total_steps = stepsError;
  if (task.task !== undefined && task.task !== 'pointing') errors.task = "the only task so far is 'pointing'";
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
