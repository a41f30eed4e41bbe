// Two evaluations side by side: their headline figures in one table, their Fitts plots next to each other.

import { api } from '../api.js';
import { field, h, replace } from '../dom.js';
import { shortId } from '../format.js';
import { jobLabel } from '../progress.js';
import { PLOTS, headlineFigures, plotFigure } from '../results.js';
import { navigate } from '../ui.js';

const COMPARED_PLOTS = PLOTS.filter(([name]) => name === 'fitts' || name === 'movement_time');

export async function renderCompare(root, { query, signal }) {
  root.append(h('h1', {}, 'Compare two evaluations'));
  let page;
  try {
    page = await api.jobs({ kind: 'evaluate', status: 'succeeded', limit: 200 });
  } catch (error) {
    root.append(h('p', { class: 'error', role: 'alert' }, `Your evaluations could not be loaded: ${error.message}`));
    return;
  }
  if (signal.aborted) return;
  const jobs = page.items;
  if (jobs.length < 2) {
    root.append(h('p', {}, `Comparing needs two succeeded evaluations; you have ${jobs.length}. `, h('a', { href: '#/jobs/new' }, 'Start one.')));
    return;
  }
  const pick = (name, chosen) => {
    const select = h('select', { name },
      h('option', { value: '' }, 'Choose an evaluation'),
      jobs.map((job) => h('option', { value: job.id, selected: job.id === chosen }, jobLabel(job))));
    return select;
  };
  const first = pick('a', query.get('a'));
  const second = pick('b', query.get('b'));
  const form = h('form', { class: 'card compare-form' },
    h('div', { class: 'grid two' }, field('Evaluation A', first), field('Evaluation B', second)),
    h('div', { class: 'actions' }, h('button', { type: 'submit', class: 'primary' }, 'Compare')));
  form.addEventListener('submit', (event) => {
    event.preventDefault();
    navigate(`/compare?a=${first.value}&b=${second.value}`);
  });
  const output = h('div', { class: 'comparison' });
  root.append(form, output);
  const [a, b] = [query.get('a'), query.get('b')];
  if (!a || !b) return;
  let summaries;
  try {
    summaries = await Promise.all([api.summary(a), api.summary(b)]);
  } catch (error) {
    output.append(h('p', { class: 'error', role: 'alert' }, error.message));
    return;
  }
  if (signal.aborted) return;
  replace(output, figuresTable([a, b], summaries), plotsSideBySide([a, b], signal));
}

function figuresTable(ids, summaries) {
  const [left, right] = summaries.map(headlineFigures);
  return h('section', { class: 'card', 'aria-labelledby': 'compared-figures' },
    h('h2', { id: 'compared-figures' }, 'Figures'),
    h('div', { class: 'table-scroll' },
      h('table', { class: 'compare' },
        h('thead', {}, h('tr', {},
          h('th', { scope: 'col' }, 'Figure'),
          ids.map((id, index) => h('th', { scope: 'col' }, h('a', { href: `#/jobs/${id}` }, `${'AB'[index]}: ${shortId(id)}`))),
          h('th', { scope: 'col' }, 'B − A'))),
        h('tbody', {}, left.map(([key, label, valueA, textA], row) => {
          const [, , valueB, textB] = right[row];
          const difference = valueA !== null && valueB !== null && key !== 'trials' ? valueB - valueA : null;
          return h('tr', { dataset: { figure: key } },
            h('th', { scope: 'row' }, label),
            h('td', { class: 'num', dataset: { value: valueA ?? '' } }, textA),
            h('td', { class: 'num', dataset: { value: valueB ?? '' } }, textB),
            h('td', { class: 'num' }, difference === null ? '–' : signed(difference, key)));
        })))));
}

function signed(value, key) {
  const text = key === 'success_rate' ? `${(value * 100).toFixed(1)} points` : value.toFixed(3);
  return value > 0 ? `+${text}` : text;
}

function plotsSideBySide(ids, signal) {
  return COMPARED_PLOTS.map(([name, caption]) =>
    h('section', { class: 'card', 'aria-label': caption },
      h('h2', {}, name === 'fitts' ? 'Fitts’ law' : 'Movement times'),
      h('div', { class: 'grid two' }, ids.map((id, index) => plotFigure(id, name, `${'AB'[index]} (${shortId(id)}): ${caption}`, signal)))));
}
