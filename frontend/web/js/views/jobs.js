// Jobs: the list with status, live progress, ETA and latest figures (polled), cancel, errors.

import { api } from '../api.js';
import { h, keepFocus, replace } from '../dom.js';
import { dateTime, shortId } from '../format.js';
import { describeJob, isActive } from '../progress.js';
import { poll } from '../ui.js';
import { cancelButton, metricsLine, progressBlock, statusBadge } from '../widgets.js';

const PAGE_SIZE = 25;
const POLL_S = 2;

export async function renderJobs(root, { query, signal }) {
  const state = {
    status: query.get('status') ?? '',
    kind: query.get('kind') ?? '',
    offset: 0,
  };
  const statusFilter = h('select', { id: 'filter-status' },
    ['', 'queued', 'running', 'cancelling', 'succeeded', 'failed', 'cancelled'].map((value) =>
      h('option', { value, selected: value === state.status }, value || 'any status')));
  const kindFilter = h('select', { id: 'filter-kind' },
    ['', 'evaluate', 'train'].map((value) => h('option', { value, selected: value === state.kind }, value || 'any kind')));
  const body = h('tbody');
  const table = h('table', { class: 'jobs' },
    h('caption', { class: 'visually-hidden' }, 'Your jobs, newest first'),
    h('thead', {}, h('tr', {}, ['Job', 'What', 'Status', 'Progress', 'Latest figures', 'Submitted', ''].map((title) => h('th', { scope: 'col' }, title)))),
    body);
  const pager = h('div', { class: 'pager' });
  const loadError = h('p', { class: 'error', role: 'alert', hidden: true });

  const refresh = async () => {
    const page = await api.jobs({ status: state.status, kind: state.kind, limit: PAGE_SIZE, offset: state.offset });
    if (signal.aborted) return;
    loadError.hidden = true;
    keepFocus(table, () => replace(body, page.items.length
      ? page.items.map((job) => jobRow(job, refresh))
      : h('tr', {}, h('td', { colspan: 7, class: 'empty' }, 'No jobs here. ', h('a', { href: '#/jobs/new' }, 'Start one.')))));
    keepFocus(pager, () => renderPager(pager, page, state, refresh));
  };
  const onFilter = () => {
    state.status = statusFilter.value;
    state.kind = kindFilter.value;
    state.offset = 0;
    refresh().catch(showError);
  };
  const showError = (error) => {
    loadError.textContent = `Your jobs could not be loaded: ${error.message}`;
    loadError.hidden = false;
  };
  statusFilter.addEventListener('change', onFilter);
  kindFilter.addEventListener('change', onFilter);

  root.append(
    h('div', { class: 'title-row' }, h('h1', {}, 'Jobs'), h('a', { class: 'button primary', href: '#/jobs/new' }, 'New job')),
    h('div', { class: 'filters' },
      h('label', { for: statusFilter.id }, 'Status'), statusFilter,
      h('label', { for: kindFilter.id }, 'Kind'), kindFilter),
    loadError,
    h('div', { class: 'table-scroll' }, table),
    pager);
  try {
    await refresh();
  } catch (error) {
    showError(error);
  }
  // Progress updates without a reload: the list is fetched again every few seconds.
  poll(refresh, POLL_S, signal, showError);
}

function jobRow(job, refresh) {
  const actions = [];
  if (isActive(job) && job.status !== 'cancelling') {
    actions.push(cancelButton('Cancel', `Job ${shortId(job.id)}`, {
      cancel: () => api.cancelJob(job.id),
      refresh,
      attributes: { 'aria-label': `Cancel job ${shortId(job.id)}`, dataset: { focusKey: `${job.id}:cancel` } },
    }));
  }
  if (job.kind === 'evaluate' && job.status === 'succeeded') {
    actions.push(h('a', { class: 'button', href: `#/jobs/${job.id}`, dataset: { focusKey: `${job.id}:results` } }, 'Results'));
  }
  return h('tr', { dataset: { jobId: job.id, status: job.status } },
    h('td', {}, h('a', { href: `#/jobs/${job.id}`, dataset: { focusKey: `${job.id}:open` } }, shortId(job.id))),
    h('td', {}, describeJob(job)),
    h('td', {}, statusBadge(job.status), job.status === 'failed' && job.error ? h('p', { class: 'error small' }, job.error) : null),
    h('td', {}, progressBlock(job)),
    h('td', {}, metricsLine(job) ?? h('span', { class: 'muted' }, '–')),
    h('td', {}, dateTime(job.created_at)),
    h('td', { class: 'row-actions' }, actions));
}

function renderPager(pager, page, state, refresh) {
  const last = Math.min(page.offset + page.items.length, page.total);
  const move = (offset) => {
    state.offset = offset;
    refresh();
  };
  replace(pager,
    h('span', {}, page.total ? `${page.offset + 1}–${last} of ${page.total}` : ''),
    page.offset > 0
      ? h('button', { type: 'button', dataset: { focusKey: 'newer' }, onclick: () => move(Math.max(page.offset - PAGE_SIZE, 0)) }, 'Newer')
      : null,
    last < page.total ? h('button', { type: 'button', dataset: { focusKey: 'older' }, onclick: () => move(page.offset + PAGE_SIZE) }, 'Older') : null);
}
