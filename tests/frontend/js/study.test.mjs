// The design-study helpers (frontend/web/js/study.js) and the study form's checks (validateStudy), on the real
// answers of GET /api/v1/tasks and /openapi.json: grid values typed as text, the conditions a plan gives, figures
// with their intervals, and the study's own bounds.

import assert from 'node:assert/strict';
import { describe, test } from 'node:test';

import {
  axisLabel,
  conditionCount,
  conditionCounts,
  effectSizeText,
  intervalText,
  isStudyActive,
  metricOf,
  parametersText,
  parseValues,
  pValueText,
} from '../../../frontend/web/js/study.js';
import { validateStudy } from '../../../frontend/web/js/validate.js';
import { pointing, studyBounds } from './api-answers.mjs';

const DEVICE_ID = '0b7a9c3e-58f4-4a44-9a8e-3f1d2c4b5a69';
const ON_POINTING = { taskInfo: pointing, limits: studyBounds, deviceSites: ['target_play', 'target_stop'] };

/** A study as the form builds it: the shipped user on the device, `changes` on top. */
function study(changes = {}) {
  return {
    name: 'panel placement',
    user: 'shipped:pointing',
    episodes: 2,
    seed: 0,
    device: { id: DEVICE_ID, position_m: [0.5, -0.1, 0.05], euler_deg: [0, 0, 0] },
    grid: { 'device.position_m.forward': [0.45, 0.55] },
    ...changes,
  };
}

describe('parseValues', () => {
  test('reads comma-separated numbers, spaces and a trailing comma allowed', () => {
    assert.deepEqual(parseValues('0.45, 0.55'), { values: [0.45, 0.55] });
    assert.deepEqual(parseValues(' -30,0 , 1e1,'), { values: [-30, 0, 10] });
    assert.deepEqual(parseValues(''), { values: [] });
    assert.deepEqual(parseValues('  '), { values: [] });
  });

  test('names the first part that is wrong', () => {
    assert.deepEqual(parseValues('0.4, forty'), { error: '“forty” is not a number' });
    assert.deepEqual(parseValues('0.4,,0.5'), { error: 'a value is missing between two commas' });
    assert.deepEqual(parseValues('0.4, 0.40'), { error: '0.40 is listed twice' });
  });
});

test('conditionCount multiplies the grid and sweeps every listed condition over it', () => {
  assert.equal(conditionCount(0, { 'device.position_m.forward': [0.4, 0.5, 0.6], 'device.euler_deg.y': [0, 30] }), 6);
  assert.equal(conditionCount(3, {}), 3);
  assert.equal(conditionCount(2, { 'task_params.dwell_time_s': [0.3, 0.5] }), 4);
  assert.equal(conditionCount(0, {}), 0);
});

test("conditionCounts says a study's conditions by their jobs' state", () => {
  const of = (...states) => ({ conditions: states.map((status) => ({ job: { status } })) });
  assert.equal(conditionCounts(of('queued', 'running', 'queued')), '3 conditions: 1 running, 2 queued');
  assert.equal(conditionCounts(of('succeeded')), '1 condition: 1 succeeded');
  assert.equal(conditionCounts(of()), '0 conditions');
});

test('a study is under way until it has been compared or has ended', () => {
  for (const status of ['queued', 'running', 'comparing', 'cancelling']) assert.ok(isStudyActive({ status }), status);
  for (const status of ['succeeded', 'failed', 'cancelled']) assert.ok(!isStudyActive({ status }), status);
});

describe('intervalText', () => {
  test("a condition's figure in its unit, with its interval", () => {
    assert.equal(intervalText({ mean: 0.91234, ci_low: 0.85, ci_high: 0.99 }, metricOf('trial_time_s').value), '0.912 s [0.850, 0.990]');
    assert.equal(intervalText({ mean: 0.75, ci_low: 0.5, ci_high: 1 }, metricOf('success_rate').value), '75.0 % [50.0, 100.0]');
  });

  test('a figure of no fixed scale keeps three significant digits', () => {
    const effort = metricOf('effort_per_trial');
    assert.equal(intervalText({ mean: 1113.048, ci_low: 1098.97, ci_high: 1127.126 }, effort.value), '1110 [1100, 1130]');
    assert.equal(intervalText({ difference: 0.012345, ci_low: -0.5, ci_high: 0.75 }, effort.difference), '+0.0123 [-0.5, +0.75]');
  });

  test('a difference reads signed, in the unit of its sentence', () => {
    const entry = { difference: -0.0842, ci_low: -0.107, ci_high: -0.061 };
    assert.equal(intervalText(entry, metricOf('trial_time_s').difference), '-84 ms [-107, -61]');
    assert.equal(intervalText({ difference: 0.125, ci_low: 0, ci_high: 0.25 }, metricOf('success_rate').difference), '+12.5 points [0.0, +25.0]');
  });

  test('without an interval the estimate stands alone; without an estimate, a dash', () => {
    assert.equal(intervalText({ mean: 1.5, ci_low: null, ci_high: null }, metricOf('throughput_bits_per_s').value), '1.50 bit/s');
    assert.equal(intervalText({ difference: null, ci_low: null, ci_high: null, error: 'needs at least 2 matched hits' }, metricOf('movement_time_s').difference), '–');
    assert.equal(intervalText(undefined, metricOf('trial_time_s').value), '–');
  });
});

test('p-values, effect sizes and parameters as the tables show them', () => {
  assert.equal(pValueText(0.0004), '< 0.001');
  assert.equal(pValueText(0.0312), '0.031');
  assert.equal(pValueText(null), '–');
  assert.equal(effectSizeText({ effect_size: 0.4123, effect_size_kind: 'd_z' }), 'd_z = 0.41');
  assert.equal(effectSizeText({ effect_size: null, effect_size_kind: 'd_z' }), '–');
  assert.equal(axisLabel('device.euler_deg.y'), 'Tilt about y (°)');
  assert.equal(axisLabel('task_params.target_radius_min_m'), 'Target radius min (m)');
  assert.equal(parametersText({ 'device.position_m.forward': 0.45, 'device.euler_deg.y': 30 }), 'Forward (m) 0.45, Tilt about y (°) 30');
  assert.equal(parametersText({}), '–');
});

test("studyLimits reads a study's own bounds from the OpenAPI document", () => {
  assert.deepEqual([studyBounds.episodes.minimum, studyBounds.episodes.maximum, studyBounds.episodes.default], [1, 1000, 20]);
  assert.equal(studyBounds.name.default, 'study');
  assert.equal(studyBounds.gridAxes, 4);
  assert.equal(studyBounds.conditions.maxItems, 64);
  assert.deepEqual([studyBounds.difference_ms.exclusiveMinimum, studyBounds.difference_ms.maximum], [0, 60000]);
  assert.deepEqual([studyBounds.rate_hz.minimum, studyBounds.target_sites.minItems], [20, 1]);
});

describe('validateStudy', () => {
  test('accepts a grid of two placements and two listed conditions', () => {
    assert.deepEqual(validateStudy(study(), ON_POINTING), {});
    const listed = study({ grid: undefined, conditions: [{ name: 'near', device: { position_m: [0.45, -0.1, 0.05], euler_deg: [0, 0, 0] } }, { name: 'far' }] });
    assert.deepEqual(validateStudy(listed, ON_POINTING), {});
  });

  test('needs two conditions and at most the API’s grid axes', () => {
    assert.match(validateStudy(study({ grid: { 'device.position_m.forward': [0.5] } }), ON_POINTING).plan, /at least two conditions/);
    const axes = Object.fromEntries(['forward', 'left', 'up'].map((axis) => [`device.position_m.${axis}`, [0, 0.1]]));
    const five = { ...axes, 'device.euler_deg.y': [0, 30], 'task_params.dwell_time_s': [0.3, 0.5] };
    assert.equal(validateStudy(study({ grid: five }), ON_POINTING).plan, 'a grid sweeps at most 4 axes; this one sweeps 5');
  });

  test('checks the evaluation every condition starts from as an evaluation', () => {
    const errors = validateStudy(study({ episodes: 0, device: { id: DEVICE_ID, position_m: [2.5, 0, 0], euler_deg: [0, 0, 0] } }), ON_POINTING);
    assert.deepEqual(Object.keys(errors).sort(), ['episodes', 'position_m']);
    const plain = validateStudy(study(), { ...ON_POINTING, deviceSites: ['button'] });
    assert.match(plain.target_sites, /no site's name starts with "target"/);
  });

  test("names the listed condition that is wrong, and the study's name", () => {
    const conditions = [{ name: 'near' }, { name: 'near' }, { name: '-far' }, { name: 'tilted', device: { position_m: [0.5, 0, 0], euler_deg: [0, 400, 0] } }];
    const errors = validateStudy(study({ name: '', grid: undefined, conditions }), ON_POINTING);
    assert.deepEqual(Object.keys(errors).sort(), ['conditions.1', 'conditions.2', 'conditions.3', 'name']);
    assert.equal(errors['conditions.1'], 'name: another condition is named near');
    assert.match(errors['conditions.2'], /^name: use 1 to 100 letters/);
    assert.equal(errors['conditions.3'], 'euler_deg: each must be from -360 to 360 °');
  });
});
