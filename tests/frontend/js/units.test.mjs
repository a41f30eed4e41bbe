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

const DEVICE_ID = '0b7a9c3e-58f4-4a44-9a8e-3f1d2c4b5a69';

describe('validateEvaluateTask', () => {
  test('accepts the API defaults with a shipped user', () => {
    assert.deepEqual(validateEvaluateTask({ user: 'shipped:pointing', episodes: 100, rate_hz: 100, seed: 0, variant: 'random' }), {});
  });

  test('names every field that is out of bounds', () => {
    const errors = validateEvaluateTask({ user: 'pointing', episodes: 1001, rate_hz: 19.5, seed: -1, variant: 'grid' });
    assert.deepEqual(Object.keys(errors).sort(), ['episodes', 'rate_hz', 'seed', 'user', 'variant']);
    assert.equal(errors.episodes, 'must be from 1 to 1,000');
  });

  test('needs a device for device targets', () => {
    assert.ok(validateEvaluateTask({ user: 'shipped:pointing', variant: 'device' }).variant);
    assert.deepEqual(validateEvaluateTask({ user: 'shipped:pointing', variant: 'device', device: { id: DEVICE_ID } }), {});
  });

  test("checks the target sites against the device's sites when they are the targets", () => {
    const device = { id: DEVICE_ID, position_m: [0.55, -0.1, 0], euler_deg: [0, 0, 90], target_sites: ['target_b'] };
    const task = { user: 'shipped:pointing', variant: 'device', device };
    assert.match(validateEvaluateTask(task, { deviceSites: ['target_a'] }).target_sites, /no site target_b/);
    assert.deepEqual(validateEvaluateTask({ ...task, variant: 'iso' }, { deviceSites: ['target_a'] }), {});
  });
});

describe('validateDevicePlacement', () => {
  test('bounds the position to 2 m and the angles to 360 degrees per axis', () => {
    const errors = validateDevicePlacement({ id: DEVICE_ID, position_m: [0, 2.01, 0], euler_deg: [0, 0, -361] });
    assert.equal(errors.position_m, 'each must be from -2 to 2 m');
    assert.equal(errors.euler_deg, 'each must be from -360 to 360 °');
  });

  test('needs a target* site unless sites are listed', () => {
    const placement = { id: DEVICE_ID, target_sites: null };
    assert.ok(validateDevicePlacement(placement, { sites: ['button'] }).target_sites);
    assert.deepEqual(validateDevicePlacement(placement, { sites: ['target'] }), {});
    assert.ok(validateDevicePlacement({ id: DEVICE_ID, target_sites: [] }).target_sites);
  });
});

describe('validateTrainTask', () => {
  test("follows PointingConfig's rules", () => {
    const params = { targets_per_episode: 0, target_radius_min_m: 0.2, target_radius_max_m: 0.1, dwell_time_s: 0, trial_timeout_s: 4 };
    const errors = validateTrainTask({ task: 'pointing', task_params: params, training: { total_steps: 1.5 } });
    assert.deepEqual(Object.keys(errors).sort(), ['dwell_time_s', 'target_radius_max_m', 'targets_per_episode', 'total_steps']);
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
