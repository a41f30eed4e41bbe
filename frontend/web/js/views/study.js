// One study: its state and each condition's evaluation with its progress (polled until the study ends), cancel;
// once compared, its results: each condition's figures with their intervals, the comparisons with their tests and
// sentences, the conditions that failed, the plots and the downloads.

import { api } from '../api.js';
import { append, h, keepFocus, replace } from '../dom.js';
import { dateTime, number, shortId } from '../format.js';
import { studyPlotFigure } from '../results.js';
import {
  STUDY_METRICS,
  conditionCounts,
  effectSizeText,
  intervalText,
  isStudyActive,
  metricOf,
  parametersText,
  pValueText,
} from '../study.js';
import { follow, notice } from '../ui.js';
import { cancelButton, downloadButtons, progressBlock, statusBadge } from '../widgets.js';

const POLL_S = 1.5;
const DOWNLOADS = [
  ['report.pdf', 'Report (PDF)', 'report.pdf'],
  ['report.html', 'Report (HTML)', 'report.html'],
  ['trials.csv', 'Trials (CSV)', 'trials.csv'],
  ['trials.parquet', 'Trials (Parquet)', 'trials.parquet'],
];
/** What each plot of a study's report shows (sim.studies.report); another plot is captioned by its name. */
const PLOT_CAPTIONS = {
  differences: 'Each comparison’s difference (B − A) with its confidence interval, one panel per metric, against the line of no difference.',
  fitts_by_condition: 'Each condition’s Fitts plot: movement time against the index of difficulty, with its fitted line.',
  grid: 'The figures over the grid’s values, one panel per metric.',
};
const PLOTS_PREFIX = 'plots/';

export async function renderStudy(root, { params: [studyId], signal }) {
  const heading = h('h1', {}, `Study ${shortId(studyId)}`);
  const overview = h('section', { class: 'card', 'aria-label': 'Status' }, h('p', { class: 'muted' }, 'Loading…'));
  const conditions = h('section', { class: 'card', 'aria-labelledby': 'conditions-heading' });
  const results = h('div', { class: 'results' });
  root.append(h('p', { class: 'crumbs' }, h('a', { href: '#/studies' }, '← All studies')), heading, overview, conditions, results);

  let study;
  try {
    study = await api.study(studyId);
  } catch (error) {
    replace(overview, h('p', { class: 'error', role: 'alert' }, error.message));
    return;
  }
  if (signal.aborted) return;
  heading.textContent = `Study ${study.name}`;
  document.title = `${heading.textContent} · simuser`;

  const showResults = (current) => {
    if (current.status === 'succeeded') renderResults(results, current, signal);
  };
  follow(study, {
    load: () => api.study(studyId),
    show: (current, refresh) => {
      keepFocus(overview, () => replace(overview, ...overviewOf(current, refresh)));
      replace(conditions, h('h2', { id: 'conditions-heading' }, 'Conditions'), conditionsTable(current));
    },
    active: isStudyActive,
    onEnd: (current) => {
      notice(`Study ${current.name} ${current.status}.`);
      showResults(current);
    },
    intervalS: POLL_S,
    signal,
    what: "The study's state",
  });
  showResults(study);
}

function overviewOf(study, refresh) {
  const facts = [
    ['Submitted', dateTime(study.created_at)],
    ['Finished', dateTime(study.finished_at)],
    ['Compared', study.baseline ? `each condition with ${study.baseline}` : 'every pair of conditions'],
  ];
  const cancel = isStudyActive(study) && study.status !== 'cancelling'
    ? cancelButton('Cancel study', `Study ${study.name}`, {
        cancel: () => api.cancelStudy(study.id),
        refresh,
        attributes: { dataset: { focusKey: 'cancel' } },
      })
    : null;
  return [
    h('div', { class: 'status-row' }, statusBadge(study.status), h('span', { dataset: { testid: 'condition-counts' } }, conditionCounts(study))),
    study.status === 'failed' ? h('p', { class: 'error', role: 'alert', dataset: { testid: 'study-error' } }, `This study failed: ${study.error ?? 'no reason was recorded'}`) : null,
    h('dl', { class: 'facts' }, facts.map(([term, value]) => [h('dt', {}, term), h('dd', {}, value)])),
    cancel ? h('div', { class: 'actions' }, cancel) : null,
  ];
}

function conditionsTable(study) {
  return h('div', { class: 'table-scroll' },
    h('table', { class: 'conditions' },
      h('thead', {}, h('tr', {}, ['Condition', 'Parameters', 'Status', 'Episodes', 'Error'].map((title) => h('th', { scope: 'col' }, title)))),
      h('tbody', {}, study.conditions.map(({ name, parameters, job }) =>
        h('tr', { dataset: { condition: name, status: job.status } },
          h('th', { scope: 'row' }, h('a', { href: `#/jobs/${job.id}` }, name)),
          h('td', {}, parametersText(parameters)),
          h('td', {}, statusBadge(job.status)),
          h('td', {}, progressBlock(job)),
          h('td', {}, job.error ? h('span', { class: 'error small' }, job.error) : h('span', { class: 'muted' }, '–')))))));
}

async function renderResults(container, study, signal) {
  const figures = h('section', { class: 'card', 'aria-labelledby': 'figures-heading' },
    h('h2', { id: 'figures-heading' }, 'Results'), h('p', { class: 'muted' }, 'Loading the analysis…'));
  replace(container, figures);
  let analysis;
  try {
    analysis = await api.studyAnalysis(study.id);
  } catch (error) {
    replace(figures, h('h2', { id: 'figures-heading' }, 'Results'), h('p', { class: 'error', role: 'alert' }, error.message));
    return;
  }
  if (signal.aborted) return;
  const level = `${Math.round(analysis.confidence_level * 100)} %`;
  const plots = study.results.filter((name) => name.startsWith(PLOTS_PREFIX)).map((name) => name.slice(PLOTS_PREFIX.length));
  replace(figures,
    h('h2', { id: 'figures-heading' }, 'Results'),
    h('p', { class: 'muted' }, `Each figure is the mean with its ${level} bootstrap interval, resampling episodes.`),
    figuresTable(analysis),
    h('h3', {}, 'Downloads'),
    downloadButtons(DOWNLOADS, (file, name) => api.studyDownload(study.id, file, `simuser-study-${shortId(study.id)}-${name}`)));
  append(container, [
    comparisonsSection(analysis, level),
    failedSection(analysis.failed_conditions ?? {}),
    plots.length
      ? h('section', { class: 'card', 'aria-labelledby': 'plots-heading' },
          h('h2', { id: 'plots-heading' }, 'Plots'),
          h('div', { class: 'plots' }, plots.map((name) => studyPlotFigure(study.id, name, PLOT_CAPTIONS[name] ?? name, signal))))
      : null]);
}

function figuresTable(analysis) {
  const conditions = Object.entries(analysis.conditions);
  const shown = STUDY_METRICS.filter(({ key }) => conditions.some(([, figures]) => figures.metrics[key]));
  return h('div', { class: 'table-scroll' },
    h('table', { class: 'study-figures' },
      h('thead', {}, h('tr', {},
        h('th', { scope: 'col' }, 'Condition'),
        shown.map(({ label }) => h('th', { scope: 'col' }, label)),
        h('th', { scope: 'col' }, 'Fitts fit'))),
      h('tbody', {}, conditions.map(([name, figures]) =>
        h('tr', { dataset: { condition: name } },
          h('th', { scope: 'row' }, name, h('div', { class: 'muted small' }, `${figures.episodes} episodes, ${figures.trials} trials`)),
          shown.map(({ key, value }) => {
            const estimate = figures.metrics[key];
            return h('td', { class: 'num', dataset: { metric: key, value: estimate?.mean ?? '' }, title: estimate?.error ?? null }, intervalText(estimate, value));
          }),
          h('td', {}, fittsText(figures.fitts)))))));
}

function fittsText(fitts) {
  if (!fitts || fitts.error) return h('span', { class: 'muted small' }, fitts?.error ?? '–');
  return `a ${number(fitts.a_s)} s, b ${number(fitts.b_s_per_bit)} s/bit, R² ${number(fitts.r_squared)}`;
}

function comparisonsSection(analysis, level) {
  const comparisons = analysis.comparisons ?? [];
  const sentences = comparisons.map(({ a, b, metrics }) => metrics.trial_time_s?.sentence && h('li', { dataset: { a, b } }, metrics.trial_time_s.sentence));
  const slopes = (analysis.fitts_slopes ?? []).map((slope) => slope.sentence && h('li', {}, slope.sentence));
  return h('section', { class: 'card', 'aria-labelledby': 'comparisons-heading' },
    h('h2', { id: 'comparisons-heading' }, 'Comparisons'),
    h('p', { class: 'muted' }, `B − A for each pair, matched trial by trial, with its ${level} interval; p-values are Holm-corrected across the pairs of each metric.`),
    h('ul', { class: 'sentences', 'aria-label': 'Trial time, in words' }, sentences),
    h('div', { class: 'table-scroll' },
      h('table', { class: 'comparisons' },
        h('thead', {}, h('tr', {}, ['Pair', 'Metric', `Difference [${level} CI]`, 'Holm p', 'Effect size', 'Significant'].map((title) => h('th', { scope: 'col' }, title)))),
        comparisons.map(({ a, b, metrics }) => {
          const entries = Object.entries(metrics);
          return h('tbody', { dataset: { a, b } }, entries.map(([key, entry], index) => {
            const metric = metricOf(key);
            return h('tr', { dataset: { metric: key } },
              index === 0 ? h('th', { scope: 'rowgroup', rowspan: entries.length }, `${b} − ${a}`) : null,
              h('td', {}, metric.label),
              h('td', { class: 'num', dataset: { value: entry.difference ?? '' }, title: entry.error ?? null }, intervalText(entry, metric.difference)),
              h('td', { class: 'num' }, pValueText(entry.p_holm)),
              h('td', { class: 'num' }, effectSizeText(entry)),
              h('td', { dataset: { significant: String(entry.significant) } }, entry.p_holm == null ? '–' : entry.significant ? 'Yes' : 'No'));
          }));
        }))),
    slopes.some(Boolean) ? [h('h3', {}, 'Fitts slopes'), h('ul', { class: 'sentences' }, slopes)] : null);
}

function failedSection(failed) {
  const entries = Object.entries(failed);
  if (!entries.length) return null;
  return h('section', { class: 'card', 'aria-labelledby': 'failed-heading', dataset: { testid: 'failed-conditions' } },
    h('h2', { id: 'failed-heading' }, 'Conditions that failed'),
    h('p', { class: 'muted' }, 'They are left out of the comparisons.'),
    h('ul', {}, entries.map(([name, error]) => h('li', { dataset: { condition: name } }, h('strong', {}, `${name}: `), error))));
}
