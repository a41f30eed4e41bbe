// For tests/frontend/test_validation.py: reads {"evaluate": [task, ...], "task_params": [params, ...]} as JSON on
// stdin and prints, for each, the fields the web UI's validation finds wrong (empty: it would send it).

import { validateEvaluateTask, validateTaskParams } from '../../../frontend/web/js/validate.js';

let input = '';
for await (const chunk of process.stdin) input += chunk;
const cases = JSON.parse(input);
console.log(JSON.stringify({
  evaluate: cases.evaluate.map((task) => Object.keys(validateEvaluateTask(task))),
  task_params: cases.task_params.map((params) => Object.keys(validateTaskParams(params))),
}));
