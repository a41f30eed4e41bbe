// Pieces several pages show: a job's status, its progress bar with ETA, its latest figures.

import { h } from './dom.js';
import { duration, integer } from './format.js';
import { jobProgress, latestMetrics } from './progress.js';

const STATUS_LABELS = {
  queued: 'Queued',
  running: 'Running',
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
