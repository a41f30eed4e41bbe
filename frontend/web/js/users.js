// Trained users as the forms offer them: which task a user does, and which shipped user a device is evaluated
// with at first. Pure: no DOM, so that Node's test runner can load it.

import { findTask, TARGET_SITE_PREFIX } from './schema.js';

/** A run config's task when it names none (as sim's RunConfig), and the task the forms train users for. */
export const DEFAULT_TASK = 'pointing';
/** The task a trained user was trained for. */
export const taskOf = (user) => user?.config?.task ?? DEFAULT_TASK;

/** The smallest target radius `user` was trained on: its config's, else its task's default; null if the task has
 * no target radius. */
export function trainedMinimumRadius(user, tasks) {
  const own = user?.config?.task_params?.target_radius_min_m;
  if (typeof own === 'number') return own;
  const declared = findTask(tasks, taskOf(user))?.parameters?.properties?.target_radius_min_m?.default;
  return typeof declared === 'number' ? declared : null;
}

/** The radii of a device's target sites (named target*), as its summary lists them; empty when it lists none. */
export function targetRadii(device) {
  const { sites = [], site_radii_m: radii = [] } = device?.summary ?? {};
  if (radii.length !== sites.length) return [];
  return sites.flatMap((site, index) => (site.startsWith(TARGET_SITE_PREFIX) ? [radii[index]] : []));
}

/**
 * The shipped user an evaluation on `device` starts with: one that sees, for a task that takes devices (the
 * device's look matters to it), unless it was trained on targets larger than the device's smallest target site;
 * then the user of its task that reads its target, with `why` saying so. `{ user: null }` when none sees.
 */
export function deviceUser(users, tasks, device) {
  const seeing = users.find((user) => user.source === 'shipped' && user.perception === 'vision' && findTask(tasks, taskOf(user))?.takes_devices);
  if (!seeing) return { user: null, why: null };
  const trained = trainedMinimumRadius(seeing, tasks);
  const radii = targetRadii(device);
  const smallest = radii.length ? Math.min(...radii) : null;
  const reading = users.find((user) => user.source === 'shipped' && user.perception !== 'vision' && taskOf(user) === taskOf(seeing));
  if (trained === null || smallest === null || smallest >= trained || !reading) return { user: seeing, why: null };
  const cm = (metres) => `${(metres * 100).toLocaleString('en', { maximumFractionDigits: 1 })} cm`;
  return {
    user: reading,
    why: `${reading.name} is chosen: this device's smallest target is ${cm(smallest)}, and ${seeing.name}, which sees, was trained on targets of ${cm(trained)} and more.`,
  };
}
