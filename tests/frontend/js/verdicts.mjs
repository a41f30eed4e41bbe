// For tests/frontend/test_validation.py: reads {"tasks": <GET /api/v1/tasks>, "openapi": </openapi.json>,
// "evaluate": [task, ...], "task_params": [params, ...]} as JSON on stdin and prints, for each case, the fields the
// web UI's validation finds wrong (empty: it would send it), judged as for the shipped pointing user; and the prefix
// of the sites the form ticks as targets.

import { TARGET_SITE_PREFIX, findTask, requestLimits } from '../../../frontend/web/js/schema.js';
import { validateEvaluateTask, validateTaskParams } from '../../../frontend/web/js/validate.js';

let input = '';
for await (const chunk of process.stdin) input += chunk;
const cases = JSON.parse(input);
const taskInfo = findTask(cases.tasks.tasks, 'pointing');
const limits = requestLimits(cases.openapi);
console.log(JSON.stringify({
  evaluate: cases.evaluate.map((task) => Object.keys(validateEvaluateTask(task, { taskInfo, limits }))),
  task_params: cases.task_params.map((params) => Object.keys(validateTaskParams(params, taskInfo))),
  target_site_prefix: TARGET_SITE_PREFIX,
}));
