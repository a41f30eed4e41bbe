// The API's answers the forms are built from (GET /api/v1/tasks and /openapi.json), as tests/frontend/test_js.py
// writes them to the file named by API_ANSWERS: the real tasks' declarations, not a copy.

import { readFileSync } from 'node:fs';

import { findTask, requestLimits, studyLimits } from '../../../frontend/web/js/schema.js';

const path = process.env.API_ANSWERS;
if (!path) throw new Error("set API_ANSWERS to a file of the API's answers (tests/frontend/test_js.py writes one)");
const answers = JSON.parse(readFileSync(path, 'utf8'));

export const { tasks } = answers.tasks;
export const pointing = findTask(tasks, 'pointing');
export const tracking = findTask(tasks, 'tracking');
export const limits = requestLimits(answers.openapi);
export const studyBounds = studyLimits(answers.openapi);
