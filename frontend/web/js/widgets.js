// Pieces several pages show: a job's (or study's) status, its progress bar with ETA, its latest figures, downloads.

import { h } from './dom.js';
import { duration, integer } from './format.js';
import { jobProgress, latestMetrics } from './progress.js';
import { actionButton, notice } from './ui.js';

const STATUS_LABELS = {
  queued: 'Queued',
  running: 'Running',
  comparing: 'Comparing',
  cancelling: 'Cancelling',
  succeeded: 'Succeeded',
  failed: 'Failed',
  cancelled: 'Cancelled',
};

export function statusBadge(status) {
  return h('span', { class: `status status-${status}`, dataset: { status } }, STATUS_LABELS[status] ?? status);
}

/** A <progress> bar (indeterminate while the fraction is unknown) with the counts and the ETA beside it. */
export function progressBlock(job) {
  const { fraction, done, total, unit, etaS } = jobProgress(job);
  const percent = fraction === null ? null : Math.round(fraction * 100);
  const bar = h('progress', { max: 100, 'aria-label': 'Progress', dataset: { percent: percent ?? '' } });
  if (percent !== null) bar.value = fraction * 100;
  const counts = total ? `${integer(done)} / ${integer(total)} ${total === 1 ? unit.replace(/s$/, '') : unit}` : '';
  const eta = etaS !== null && job.status !== 'succeeded' ? `ETA ${duration(etaS)}` : '';
  return h('div', { class: 'progress-block' },
    bar,
    h('span', { class: 'progress-text' }, [percent === null ? 'starting…' : `${percent} %`, counts, eta].filter(Boolean).join(' · ')));
}

export function metricsLine(job) {
  const pairs = latestMetrics(job);
  if (!pairs.length) return null;
  return h('ul', { class: 'metrics', 'aria-label': 'Latest figures' },
    pairs.map(([label, value]) => h('li', {}, h('span', { class: 'muted' }, `${label} `), value)));
}

/**
 * Buttons that fetch files with the bearer header (a link cannot send it): `files` are [file, label, filename],
 * `save(file, filename)` fetches and saves one. A failure is said below the buttons.
 */
export function downloadButtons(files, save) {
  const failure = h('p', { class: 'error', role: 'alert', hidden: true });
  const buttons = files.map(([file, label, filename]) => actionButton(label, async () => {
    failure.hidden = true;
    try {
      await save(file, filename);
    } catch (error) {
      failure.textContent = `${label} could not be downloaded: ${error.message}`;
      failure.hidden = false;
    }
  }, { dataset: { download: file } }));
  return h('div', {}, h('div', { class: 'actions' }, buttons), failure);
}

/**
 * A button that cancels `what` (e.g. "Job 1a2b3c4d") with `cancel()`, says in a notice how that went, then
 * `refresh()`es what the page shows of it.
 */
export function cancelButton(label, what, { cancel, refresh, attributes = {} }) {
  return actionButton(label, async () => {
    try {
      await cancel();
      notice(`${what} cancelled.`);
    } catch (error) {
      notice(`${what} could not be cancelled: ${error.message}`);
    }
    await refresh();
  }, attributes);
}
