// Studies: the list, newest first, with each study's state and its conditions' counts (polled).

import { api } from '../api.js';
import { h, keepFocus, replace } from '../dom.js';
import { dateTime } from '../format.js';
import { conditionCounts } from '../study.js';
import { poll } from '../ui.js';
import { statusBadge } from '../widgets.js';

const POLL_S = 2;

export async function renderStudies(root, { signal }) {
  const body = h('tbody');
  const table = h('table', { class: 'studies' },
    h('caption', { class: 'visually-hidden' }, 'Your design studies, newest first'),
    h('thead', {}, h('tr', {}, ['Study', 'Status', 'Conditions', 'Submitted', 'Finished'].map((title) => h('th', { scope: 'col' }, title)))),
    body);
  const loadError = h('p', { class: 'error', role: 'alert', hidden: true });
  const refresh = async () => {
    const studies = await api.studies();
    if (signal.aborted) return;
    loadError.hidden = true;
    keepFocus(table, () => replace(body, studies.length
      ? studies.map(studyRow)
      : h('tr', {}, h('td', { colspan: 5, class: 'empty' }, 'No studies yet. ', h('a', { href: '#/studies/new' }, 'Plan one.')))));
  };
  const showError = (error) => {
    loadError.textContent = `Your studies could not be loaded: ${error.message}`;
    loadError.hidden = false;
  };
  root.append(
    h('div', { class: 'title-row' }, h('h1', {}, 'Studies'), h('a', { class: 'button primary', href: '#/studies/new' }, 'New study')),
    h('p', { class: 'lead' }, 'A design study evaluates the user on several designs or placements of a device, with the same episodes for each, and says which differences are larger than the simulation’s own noise.'),
    loadError,
    h('div', { class: 'table-scroll' }, table));
  try {
    await refresh();
  } catch (error) {
    showError(error);
  }
  poll(refresh, POLL_S, signal, showError);
}

function studyRow(study) {
  return h('tr', { dataset: { studyId: study.id, status: study.status } },
    h('td', {}, h('a', { href: `#/studies/${study.id}`, dataset: { focusKey: `${study.id}:open` } }, study.name)),
    h('td', {}, statusBadge(study.status), study.status === 'failed' && study.error ? h('p', { class: 'error small' }, study.error) : null),
    h('td', { dataset: { testid: 'condition-counts' } }, conditionCounts(study)),
    h('td', {}, dateTime(study.created_at)),
    h('td', {}, dateTime(study.finished_at)));
}
