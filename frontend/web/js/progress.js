// What a job's progress means for the pages: fraction done, ETA, the figures worth showing.

import { dateTime, plural, shortId } from './format.js';

export const ACTIVE_STATUSES = new Set(['queued', 'running', 'cancelling']);

export function isActive(job) {
  return ACTIVE_STATUSES.has(job.status);
}

/** {done, total, unit} from a training's steps or an evaluation's episodes, or null before the first report. */
function counts(job) {
  const progress = job.progress ?? {};
  if (job.kind === 'train' && Number.isFinite(progress.total_steps) && progress.total_steps > 0) {
    return { done: progress.steps_done ?? 0, total: progress.total_steps, unit: 'steps' };
  }
  if (job.kind === 'evaluate' && Number.isFinite(progress.total_episodes) && progress.total_episodes > 0) {
    return { done: progress.episodes_done ?? 0, total: progress.total_episodes, unit: 'episodes' };
  }
  return null;
}

/**
 * {fraction (0..1, or null when unknown), done, total, unit, etaS (null when unknown)}.
 * A succeeded job is complete whatever it last reported; an evaluation without its own ETA gets one
 * from its pace so far (`now` in ms, for tests).
 */
export function jobProgress(job, now = Date.now()) {
  const count = counts(job);
  let fraction = count ? Math.min(Math.max(count.done / count.total, 0), 1) : null;
  if (job.status === 'succeeded') fraction = 1;
  else if (job.status === 'queued' && fraction === null) fraction = 0;
  let etaS = null;
  if (isActive(job) && job.status !== 'queued') {
    const reported = job.progress?.eta_s;
    if (Number.isFinite(reported)) etaS = reported;
    else if (fraction > 0 && fraction < 1 && job.started_at) {
      const elapsedS = (now - new Date(job.started_at).getTime()) / 1000;
      etaS = elapsedS > 0 ? (elapsedS * (1 - fraction)) / fraction : null;
    }
  } else if (job.status === 'succeeded') {
    etaS = 0;
  }
  return { fraction, done: count?.done ?? null, total: count?.total ?? null, unit: count?.unit ?? null, etaS };
}

/** The latest figures a job reported, as [label, text] pairs: training metrics, or an evaluation's outcome. */
export function latestMetrics(job) {
  const progress = job.progress ?? {};
  const metrics = progress.metrics ?? {};
  const pairs = [];
  const add = (label, value, format) => {
    if (Number.isFinite(value)) pairs.push([label, format(value)]);
  };
  add('success', metrics.success_rate ?? progress.success_rate, (v) => `${(v * 100).toFixed(1)} %`);
  add('return', metrics.episode_return, (v) => v.toFixed(2));
  add('episode length', metrics.episode_length, (v) => v.toFixed(0));
  add('steps/s', progress.steps_per_s ?? metrics.steps_per_s, (v) => v.toFixed(0));
  add('trials', progress.trials, (v) => String(v));
  return pairs;
}

/** One line about what a job runs. */
export function describeJob(job) {
  const config = job.config ?? {};
  if (job.kind === 'evaluate') {
    const user = String(config.user ?? '?');
    const variant = config.variant ? `, ${config.variant} targets` : '';
    const device = config.device?.id ? ', on a device' : '';
    const who = user.startsWith('shipped:') ? user : `training ${user.slice(0, 8)}`;
    return `evaluate ${who}: ${Number.isFinite(config.episodes) ? plural(config.episodes, 'episode') : '? episodes'}${variant}${device}`;
  }
  const steps = config.training?.total_steps;
  const start = config.training?.init_from ? ` from ${config.training.init_from}` : '';
  const variant = config.task_params?.variant ? `, ${config.task_params.variant} targets` : '';
  return `train ${config.task ?? 'pointing'}${start}${variant}: ${Number.isFinite(steps) ? steps.toLocaleString('en') : '?'} steps`;
}

/** A finished job as a choice in a list: its short id, what it ran and when it ended. */
export function jobLabel(job) {
  return `${shortId(job.id)}: ${describeJob(job)} (${dateTime(job.finished_at)})`;
}
