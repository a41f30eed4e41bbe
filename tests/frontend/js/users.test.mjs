// Which shipped user a device is evaluated with at first (frontend/web/js/users.js), on the real tasks' declarations.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { deviceUser, targetRadii, trainedMinimumRadius } from '../../../frontend/web/js/users.js';
import { pointing, tasks } from './api-answers.mjs';

const reading = { id: 'shipped:pointing', name: 'pointing', source: 'shipped', perception: 'target', config: { task: 'pointing', task_params: { target_radius_min_m: 0.01 } } };
const seeing = { id: 'shipped:pointing_vision', name: 'pointing_vision', source: 'shipped', perception: 'vision', config: { task: 'pointing', task_params: {} } };
const tracking = { id: 'shipped:tracking', name: 'tracking', source: 'shipped', perception: 'target', config: { task: 'tracking' } };
const users = [reading, seeing, tracking];

/** A device summary with target sites of `radius` and a small site that is no target. */
const device = (radius, listed = true) => ({
  id: 'd1',
  summary: { sites: ['target_a', 'target_b', 'label'], ...(listed ? { site_radii_m: [radius, 2 * radius, 0.002] } : {}) },
});

test('a user that sets no minimum radius was trained on its task default', () => {
  assert.equal(trainedMinimumRadius(seeing, tasks), pointing.parameters.properties.target_radius_min_m.default);
  assert.equal(trainedMinimumRadius(reading, tasks), 0.01);
});

test('only the target sites count, and a summary without radii lists none', () => {
  assert.deepEqual(targetRadii(device(0.015)), [0.015, 0.03]);
  assert.deepEqual(targetRadii(device(0.015, false)), []);
});

test('a device with targets as large as the seeing user learnt gets the seeing user', () => {
  assert.deepEqual(deviceUser(users, tasks, device(0.05)), { user: seeing, why: null });
});

test('a device with smaller targets gets the user that reads them, saying why', () => {
  const { user, why } = deviceUser(users, tasks, device(0.015));
  assert.equal(user, reading);
  assert.match(why, /smallest target is 1\.5 cm, and pointing_vision, which sees, was trained on targets of 5 cm and more/);
});

test('a device uploaded before radii were listed, or no user that sees, changes nothing', () => {
  assert.deepEqual(deviceUser(users, tasks, device(0.015, false)), { user: seeing, why: null });
  assert.deepEqual(deviceUser([reading, tracking], tasks, device(0.015)), { user: null, why: null });
});
