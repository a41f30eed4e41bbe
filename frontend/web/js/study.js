// A design study as the pages show it: the grid's values and the conditions a plan gives, a study's state and its
// conditions' counts, and the analysis's figures with their intervals, differences and tests. Pure functions.

import { number, plural } from './format.js';
import { ACTIVE_STATUSES } from './progress.js';
import { labelOf } from './schema.js';

/** The device's placement axes the form sweeps, as the API names them (the grid also takes a task parameter). */
export const PLACEMENT_AXES = Object.freeze([
  ['device.position_m.forward', 'Forward (m)'],
  ['device.position_m.left', 'Left (m)'],
  ['device.position_m.up', 'Up (m)'],
  ['device.euler_deg.y', 'Tilt about y (°)'],
]);
/** A grid axis over a task parameter is this prefix and the parameter's name. */
export const TASK_PARAMETER_AXIS = 'task_params.';

const DASH = '–';
/** Conditions' states in the order the counts name them. */
const COUNTED_STATES = ['running', 'queued', 'cancelling', 'succeeded', 'failed', 'cancelled'];

/**
 * The figures of a condition and of a comparison, in reading order: how a value reads (`value`) and how a
 * difference B − A reads (`difference`; none for throughput, which is not compared), each as {scale, unit, and
 * digits (decimals) or significant (digits)}.
 */
export const STUDY_METRICS = Object.freeze([
  { key: 'success_rate', label: 'Success rate', value: { scale: 100, unit: '%', digits: 1 }, difference: { scale: 100, unit: 'points', digits: 1 } },
  { key: 'trial_time_s', label: 'Trial time', value: { scale: 1, unit: 's', digits: 3 }, difference: { scale: 1000, unit: 'ms', digits: 0 } },
  { key: 'movement_time_s', label: 'Movement time (hits)', value: { scale: 1, unit: 's', digits: 3 }, difference: { scale: 1000, unit: 'ms', digits: 0 } },
  { key: 'throughput_bits_per_s', label: 'Throughput', value: { scale: 1, unit: 'bit/s', digits: 2 }, difference: null },
  { key: 'effort_per_trial', label: 'Effort per trial', value: { scale: 1, unit: '', significant: 3 }, difference: { scale: 1, unit: '', significant: 3 } },
  { key: 'shoulder_torque_nm', label: 'Shoulder torque', value: { scale: 1, unit: 'N·m', digits: 2 }, difference: { scale: 1, unit: 'N·m', digits: 2 } },
]);

/** A metric of the analysis by its key; one the page does not know reads as its key, unscaled. */
export function metricOf(key) {
  const plain = { scale: 1, unit: '', significant: 3 };
  return STUDY_METRICS.find((metric) => metric.key === key) ?? { key, label: key, value: plain, difference: plain };
}

export function isStudyActive(study) {
  return ACTIVE_STATUSES.has(study.status) || study.status === 'comparing';
}

/**
 * Comma-separated numbers, as a grid axis is typed: {values} (none for an empty text; a trailing comma is
 * allowed), or {error} about the first part that is not a number, or a value listed twice.
 */
export function parseValues(text) {
  const parts = text.split(',').map((part) => part.trim());
  if (parts.at(-1) === '') parts.pop();
  const values = [];
  for (const part of parts) {
    if (part === '') return { error: 'a value is missing between two commas' };
    const value = Number(part);
    if (!Number.isFinite(value)) return { error: `“${part}” is not a number` };
    if (values.includes(value)) return { error: `${part} is listed twice` };
    values.push(value);
  }
  return { values };
}

/**
 * How many conditions a plan gives, as the API expands it: every listed condition (or the study's own evaluation,
 * when none is listed) in every combination of the grid's values (`grid`: axis → values).
 */
export function conditionCount(listed, grid) {
  const axes = Object.values(grid);
  if (!listed && !axes.length) return 0;
  return Math.max(listed, 1) * axes.reduce((count, values) => count * values.length, 1);
}

/** "3 conditions: 1 running, 2 queued": a study's conditions by the state of their jobs. */
export function conditionCounts(study) {
  const counts = {};
  for (const { job } of study.conditions) counts[job.status] = (counts[job.status] ?? 0) + 1;
  const parts = COUNTED_STATES.filter((state) => counts[state]).map((state) => `${counts[state]} ${state}`);
  return `${plural(study.conditions.length, 'condition')}${parts.length ? `: ${parts.join(', ')}` : ''}`;
}

/** A grid axis in words: 'device.position_m.forward' → 'Forward (m)', 'task_params.dwell_time_s' → 'Dwell time (s)'. */
export function axisLabel(axis) {
  const placement = PLACEMENT_AXES.find(([name]) => name === axis);
  if (placement) return placement[1];
  return axis.startsWith(TASK_PARAMETER_AXIS) ? labelOf(axis.slice(TASK_PARAMETER_AXIS.length)) : axis;
}

/** What sets a condition apart: "Forward (m) 0.45, Tilt about y (°) 30", or a dash for none. */
export function parametersText(parameters) {
  const entries = Object.entries(parameters ?? {});
  return entries.length ? entries.map(([axis, value]) => `${axisLabel(axis)} ${value}`).join(', ') : DASH;
}

/** `value` in a metric's unit ({scale, unit, digits or significant}); `signed` writes + before a positive one. */
function amount(value, { scale, unit, digits, significant }, signed = false) {
  if (!Number.isFinite(value)) return DASH;
  const scaled = value * scale;
  const text = significant ? scaled.toLocaleString('en', { maximumSignificantDigits: significant, useGrouping: false }) : number(scaled, digits);
  return `${signed && value > 0 ? '+' : ''}${text}${unit ? ` ${unit}` : ''}`;
}

/**
 * An estimate with its confidence interval, "0.912 s [0.850, 0.990]"; the estimate alone where the interval is
 * missing, a dash without one. `estimate` is {mean, ci_low, ci_high} (a condition's figure) or a comparison's
 * {difference, ci_low, ci_high}, which reads signed.
 */
export function intervalText(estimate, format) {
  const signed = estimate && 'difference' in estimate;
  const value = signed ? estimate.difference : estimate?.mean;
  if (!Number.isFinite(value)) return DASH;
  const shown = amount(value, format, signed);
  const [low, high] = [estimate.ci_low, estimate.ci_high];
  if (!Number.isFinite(low) || !Number.isFinite(high)) return shown;
  const bare = { ...format, unit: '' };
  return `${shown} [${amount(low, bare, signed)}, ${amount(high, bare, signed)}]`;
}

/** A p-value as the tables show it: three decimals, "< 0.001" below that. */
export function pValueText(p) {
  if (!Number.isFinite(p)) return DASH;
  return p < 0.001 ? '< 0.001' : p.toFixed(3);
}

/** A comparison's effect size with its kind: "d_z = 0.41", "difference in proportions = 0.07". */
export function effectSizeText(entry) {
  return Number.isFinite(entry.effect_size) ? `${entry.effect_size_kind} = ${number(entry.effect_size, 2)}` : DASH;
}
