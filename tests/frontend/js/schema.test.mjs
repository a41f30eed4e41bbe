// What the form reads from the API's declarations (frontend/web/js/schema.js), on the real answers of
// GET /api/v1/tasks and /openapi.json: one input per job parameter with its bounds, labels from the names, ranges
// in words, the default placement and the evaluation's own bounds.

import assert from 'node:assert/strict';
import { describe, test } from 'node:test';

import {
  defaultPlacement,
  labelOf,
  parameterFields,
  problemOf,
  rangePairs,
  rangeText,
  trainingVariants,
} from '../../../frontend/web/js/schema.js';
import { limits, pointing, tracking } from './api-answers.mjs';

describe('parameterFields', () => {
  test("gives pointing's form a field per job parameter, with the schema's default and bounds", () => {
    const fields = parameterFields(pointing.job_parameters);
    const schemas = pointing.job_parameters.properties;
    assert.deepEqual(fields.map((spec) => spec.name), Object.keys(schemas));
    assert.ok(fields.length >= 5);
    for (const spec of fields) {
      const schema = schemas[spec.name];
      assert.equal(spec.value, schema.default, spec.name);
      assert.equal(spec.min, schema.minimum ?? schema.exclusiveMinimum, spec.name);
      assert.equal(spec.max, schema.maximum, spec.name);
      assert.ok(spec.step > 0 && (schema.type !== 'integer' || spec.step === 1), spec.name);
    }
  });

  test('labels a field by its name and unit, and hints its description and range', () => {
    const dwell = parameterFields(pointing.job_parameters).find((spec) => spec.name === 'dwell_time_s');
    assert.equal(dwell.label, 'Dwell time (s)');
    assert.equal(dwell.hint, `${pointing.job_parameters.properties.dwell_time_s.description} More than 0 and at most 10 s.`);
    assert.equal(dwell.step, 0.01);
  });

  test('gives a task without job parameters no fields', () => {
    assert.deepEqual(parameterFields(tracking.job_parameters), []);
  });
});

test('labelOf writes the unit of the name in brackets', () => {
  assert.equal(labelOf('target_radius_min_m'), 'Target radius min (m)');
  assert.equal(labelOf('targets_per_episode'), 'Targets per episode');
  assert.equal(labelOf('rate_hz'), 'Rate (Hz)');
});

test('rangeText and problemOf read inclusive and open ends', () => {
  assert.equal(rangeText({ type: 'integer', minimum: 0, maximum: 2 ** 31 - 1 }), 'from 0 to 2,147,483,647');
  assert.equal(rangeText({ type: 'number', exclusiveMinimum: 0, maximum: 0.5 }, 'm'), 'more than 0 and at most 0.5 m');
  assert.equal(problemOf(0, { type: 'number', exclusiveMinimum: 0 }), 'must be more than 0');
  assert.equal(problemOf(Number.NaN, { type: 'number' }), 'enter a number');
  assert.equal(problemOf(null, { anyOf: [{ type: 'array', items: { type: 'string' } }, { type: 'null' }] }), null);
});

test("rangePairs finds pointing's radius range", () => {
  assert.deepEqual(rangePairs(pointing.job_parameters), [['target_radius_min_m', 'target_radius_max_m']]);
});

test("the default placement and the variants are the task's", () => {
  const { properties } = pointing.parameters;
  assert.deepEqual(defaultPlacement(pointing), {
    position_m: properties.device_position_m.default,
    euler_deg: properties.device_euler_deg.default,
  });
  assert.deepEqual(trainingVariants(pointing), pointing.variants.filter((variant) => variant !== 'device'));
});

test("requestLimits reads the evaluation's own bounds and defaults from the OpenAPI document", () => {
  assert.deepEqual([limits.episodes.minimum, limits.episodes.maximum, limits.episodes.default], [1, 1000, 100]);
  // Unset, the rate is the user's training rate: the input starts empty, with the bounds of a set rate.
  assert.deepEqual([limits.rate_hz.minimum, limits.rate_hz.maximum, limits.rate_hz.default], [20, 500, null]);
  assert.deepEqual([limits.target_sites.minItems, limits.target_sites.maxItems], [1, 100]);
});
