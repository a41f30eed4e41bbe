// The web UI's pure modules under Node's test runner: validation, CSV sorting, job progress, formatting.

import assert from 'node:assert/strict';
import { describe, test } from 'node:test';

import { parseCsv, sortRows } from '../../../frontend/web/js/csv.js';
import { duration, percent } from '../../../frontend/web/js/format.js';
import { describeJob, isActive, jobProgress, latestMetrics } from '../../../frontend/web/js/progress.js';
import {
  validateDeviceFile,
  validateDevicePlacement,
  validateEvaluateTask,
  validateTrainTask,
} from '../../../frontend/web/js/validate.js';
import { limits, pointing, tracking } from './api-answers.mjs';

const DEVICE_ID = '0b7a9c3e-58f4-4a44-9a8e-3f1d2c4b5a69';
const ON_POINTING = { taskInfo: pointing, limits };

describe('validateEvaluateTask', () => {
  test('accepts the API defaults with a shipped user', () => {
    assert.deepEqual(validateEvaluateTask({ user: 'shipped:pointing', episodes: 100, rate_hz: 100, seed: 0, variant: 'random' }, ON_POINTING), {});
  });

  test("leaves the rate to the user's training rate when it is unset or null", () => {
    assert.deepEqual(validateEvaluateTask({ user: 'shipped:pointing', episodes: 100, seed: 0 }, ON_POINTING), {});
    assert.deepEqual(validateEvaluateTask({ user: 'shipped:pointing', rate_hz: null }, ON_POINTING), {});
  });

  test('names every field that is out of bounds', () => {
    const errors = validateEvaluateTask({ user: 'pointing', episodes: 1001, rate_hz: 19.5, seed: -1, variant: 'grid' }, ON_POINTING);
    assert.deepEqual(Object.keys(errors).sort(), ['episodes', 'rate_hz', 'seed', 'user', 'variant']);
    assert.equal(errors.episodes, 'must be from 1 to 1,000');
    assert.equal(errors.variant, 'must be one of random, iso, device');
  });

  test('needs a device for device targets', () => {
    assert.ok(validateEvaluateTask({ user: 'shipped:pointing', variant: 'device' }, ON_POINTING).variant);
    assert.deepEqual(validateEvaluateTask({ user: 'shipped:pointing', variant: 'device', device: { id: DEVICE_ID } }, ON_POINTING), {});
  });

  test("checks the target sites against the device's sites when they are the targets", () => {
    const device = { id: DEVICE_ID, position_m: [0.55, -0.1, 0], euler_deg: [0, 0, 90], target_sites: ['target_b'] };
    const task = { user: 'shipped:pointing', variant: 'device', device };
    assert.match(validateEvaluateTask(task, { ...ON_POINTING, deviceSites: ['target_a'] }).target_sites, /no site target_b/);
    assert.deepEqual(validateEvaluateTask({ ...task, variant: 'iso' }, { ...ON_POINTING, deviceSites: ['target_a'] }), {});
  });

  test("checks task_params against the task's job parameters, ranges merged with the trained user's", () => {
    const check = (params, trainedParams = {}) => validateEvaluateTask({ user: 'shipped:pointing', task_params: params }, { ...ON_POINTING, trainedParams });
    assert.deepEqual(check({ dwell_time_s: 0.2, targets_per_episode: 3 }), {});
    assert.deepEqual(check({ dwell_time_s: 0 }), { dwell_time_s: 'must be more than 0 and at most 10' });
    assert.deepEqual(check({ iso_target_count: 2.5 }), { iso_target_count: 'must be a whole number' });
    assert.match(check({ plane_depth_m: 0.1 }).plane_depth_m, /^is not a parameter to set here; those are: target_radius_min_m, /);
    assert.deepEqual(check({ target_radius_max_m: 0.03 }), { target_radius_max_m: 'must not be less than the target radius min (0.05)' });
    assert.deepEqual(check({ target_radius_max_m: 0.03 }, { target_radius_min_m: 0.02 }), {});
  });

  test("a user of a task without variants, devices or parameters is evaluated on its own task", () => {
    const task = { user: 'shipped:tracking', variant: 'iso', device: { id: DEVICE_ID }, task_params: { dwell_time_s: 1 } };
    const errors = validateEvaluateTask(task, { taskInfo: tracking, limits });
    assert.deepEqual(Object.keys(errors).sort(), ['device', 'task_params', 'variant']);
    assert.deepEqual(validateEvaluateTask({ user: 'shipped:tracking' }, { taskInfo: tracking, limits }), {});
  });
});

describe('validateDevicePlacement', () => {
  test("bounds the position and the angles as the task's config does", () => {
    const errors = validateDevicePlacement({ id: DEVICE_ID, position_m: [0, 2.01, 0], euler_deg: [0, 0, -361] }, ON_POINTING);
    assert.equal(errors.position_m, 'each must be from -2 to 2 m');
    assert.equal(errors.euler_deg, 'each must be from -360 to 360 °');
  });

  test('needs a target* site unless sites are listed', () => {
    const placement = { id: DEVICE_ID, target_sites: null };
    assert.ok(validateDevicePlacement(placement, { ...ON_POINTING, sites: ['button'] }).target_sites);
    assert.deepEqual(validateDevicePlacement(placement, { ...ON_POINTING, sites: ['target'] }), {});
    assert.ok(validateDevicePlacement({ id: DEVICE_ID, target_sites: [] }, ON_POINTING).target_sites);
  });
});

describe('validateTrainTask', () => {
  test("follows the task's config", () => {
    const params = { targets_per_episode: 0, target_radius_min_m: 0.2, target_radius_max_m: 0.1, dwell_time_s: 0, trial_timeout_s: 4 };
    const errors = validateTrainTask({ task: 'pointing', task_params: params, training: { total_steps: 1.5 } }, { taskInfo: pointing });
    assert.deepEqual(Object.keys(errors).sort(), ['dwell_time_s', 'target_radius_max_m', 'targets_per_episode', 'total_steps']);
  });

  test('takes no device targets, which need a device', () => {
    const errors = validateTrainTask({ task: 'pointing', task_params: { variant: 'device' } }, { taskInfo: pointing });
    assert.deepEqual(errors, { variant: 'must be one of random, iso' });
  });
});

test('validateDeviceFile refuses other types and empty files before the upload', () => {
  assert.match(validateDeviceFile({ name: 'model.stl', size: 10 }), /neither/);
  assert.match(validateDeviceFile({ name: 'model.xml', size: 0 }), /empty/);
  assert.equal(validateDeviceFile({ name: 'Model.ZIP', size: 10 }), null);
});

test('sortRows sorts numbers numerically, both ways, and keeps ties in order', () => {
  const { columns, rows } = parseCsv('trial,time,hit\n0,2.5,1\n1,10,0\n2,2.5,1\n');
  assert.deepEqual(columns, ['trial', 'time', 'hit']);
  assert.deepEqual(sortRows(rows, 1).map((row) => row[0]), [0, 2, 1]);
  assert.deepEqual(sortRows(rows, 1, false).map((row) => row[0]), [1, 0, 2]);
});

describe('jobProgress', () => {
  test('a training counts steps and takes its ETA', () => {
    const job = { kind: 'train', status: 'running', progress: { steps_done: 250, total_steps: 1000, eta_s: 30 } };
    assert.deepEqual(jobProgress(job), { fraction: 0.25, done: 250, total: 1000, unit: 'steps', etaS: 30 });
  });

  test('an evaluation without an ETA gets one from its pace', () => {
    const started = Date.parse('2026-01-01T00:00:00Z');
    const job = { kind: 'evaluate', status: 'running', started_at: '2026-01-01T00:00:00Z', progress: { episodes_done: 1, total_episodes: 4 } };
    assert.equal(jobProgress(job, started + 10_000).etaS, 30);
  });

  test('a succeeded job is complete whatever it reported last', () => {
    const job = { kind: 'evaluate', status: 'succeeded', progress: { trials: 28 } };
    assert.equal(jobProgress(job).fraction, 1);
    assert.equal(isActive(job), false);
    assert.deepEqual(latestMetrics(job), [['trials', '28']]);
  });
});

test('describeJob says what a job runs', () => {
  const evaluation = { kind: 'evaluate', config: { user: 'shipped:pointing', episodes: 2, variant: 'device', device: { id: DEVICE_ID } } };
  assert.equal(describeJob(evaluation), 'evaluate shipped:pointing: 2 episodes, device targets, on a device');
  const training = { kind: 'train', config: { task: 'pointing', training: { total_steps: 200000, init_from: 'shipped:pointing' } } };
  assert.equal(describeJob(training), 'train pointing from shipped:pointing: 200,000 steps');
});

test('format', () => {
  assert.equal(percent(0.5942), '59.4 %');
  assert.equal(duration(3725), '1 h 2 min');
  assert.equal(duration(Infinity), '–');
});
