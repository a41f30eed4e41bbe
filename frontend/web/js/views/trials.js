// The per-trial table of an evaluation (trials.csv), sortable by any column with buttons in the headers.

import { api } from '../api.js';
import { h, replace } from '../dom.js';
import { parseCsv, sortRows } from '../csv.js';
import { plural } from '../format.js';

/** Columns shown as they are; the others with 3 decimals. */
const WHOLE_COLUMNS = new Set(['episode', 'trial', 'hit']);

function cellText(column, value) {
  if (typeof value !== 'number') return value;
  if (column === 'hit') return value ? 'yes' : 'no';
  return WHOLE_COLUMNS.has(column) ? String(value) : value.toFixed(3);
}

export async function trialsTable(jobId) {
  let parsed;
  try {
    parsed = parseCsv(await api.trialsCsv(jobId));
  } catch (error) {
    return h('p', { class: 'error', role: 'alert' }, `The trials could not be loaded: ${error.message}`);
  }
  const { columns, rows } = parsed;
  const sort = { index: null, ascending: true };
  const body = h('tbody');
  const headers = columns.map((column, index) => {
    const button = h('button', { type: 'button', class: 'sort', onclick: () => sortBy(index) }, column);
    return h('th', { scope: 'col', 'aria-sort': 'none', dataset: { column } }, button);
  });
  const fill = (ordered) =>
    replace(body, ordered.map((row) => h('tr', {}, row.map((value, index) => h('td', { class: typeof value === 'number' ? 'num' : null }, cellText(columns[index], value))))));
  const sortBy = (index) => {
    sort.ascending = sort.index === index ? !sort.ascending : true;
    sort.index = index;
    headers.forEach((header, i) => header.setAttribute('aria-sort', i === index ? (sort.ascending ? 'ascending' : 'descending') : 'none'));
    fill(sortRows(rows, index, sort.ascending));
  };
  fill(rows);
  return h('div', {},
    h('p', { class: 'hint' }, `${plural(rows.length, 'trial')}. Choose a column's name to sort by it; choose it again to reverse.`),
    h('div', { class: 'table-scroll tall' },
      h('table', { class: 'trials' },
        h('caption', { class: 'visually-hidden' }, 'One row per trial'),
        h('thead', {}, h('tr', {}, headers)),
        body)));
}
