// An evaluation's results as the pages show them: headline figures from its summary, and its plots (a study's too).

import { api } from './api.js';
import { h, replace } from './dom.js';
import { integer, number, percent, seconds } from './format.js';

/** The plots an evaluation draws (sim.evaluation: plots/<name>.svg), with what each shows. */
export const PLOTS = [
  ['fitts', 'Fitts’ law: movement time against the index of difficulty, 5 × 5 groups of distance and width, with the fitted line.'],
  ['movement_time', 'Distribution of the movement times of the hit trials.'],
  ['projected_by_width', 'Mean projected position and velocity over time, one line per target width.'],
  ['min_jerk', 'A median trial’s projected position and velocity next to its minimum-jerk profile.'],
];

/**
 * The headline figures: [key, label, value (the summary's number, or null), text]. `key` names the figure for
 * tests and comparisons.
 */
export function headlineFigures(summary) {
  const fitts = summary.fitts ?? {};
  const throughput = summary.throughput ?? {};
  const figure = (key, label, value, format) =>
    Number.isFinite(value) ? [key, label, value, format(value)] : [key, label, null, '–'];
  return [
    figure('success_rate', 'Success rate', summary.success_rate, (v) => percent(v)),
    figure('mean_movement_time_s', 'Mean movement time (hits)', summary.mean_movement_time_s, (v) => seconds(v)),
    figure('mean_trial_time_s', 'Mean trial time', summary.mean_trial_time_s, (v) => seconds(v)),
    figure('fitts_a_s', 'Fitts a (intercept)', fitts.a_s, (v) => seconds(v)),
    figure('fitts_b_s_per_bit', 'Fitts b (slope)', fitts.b_s_per_bit, (v) => `${number(v)} s/bit`),
    figure('fitts_r_squared', 'Fitts R²', fitts.r_squared, (v) => number(v)),
    figure(
      'fitts_between_targets_r_squared',
      'Fitts R² between targets (without each episode’s first reach)',
      summary.fitts_between_targets?.r_squared,
      (v) => number(v),
    ),
    figure('throughput', 'Effective throughput', throughput.throughput_bits_per_s, (v) => `${number(v, 2)} bit/s`),
    figure('trials', 'Trials (hits)', summary.trials, (v) => `${integer(v)} (${integer(summary.hits)})`),
  ];
}

/** Why a figure is missing, as the summary says (too few trials to fit, ...). */
function missingNotes(summary) {
  return [
    summary.fitts?.error ? `Fitts fit: ${summary.fitts.error}` : null,
    summary.throughput?.error ? `Throughput: ${summary.throughput.error}` : null,
  ].filter(Boolean);
}

/** The simulation's own warning (MuJoCo had to reset it, or warned), as the summary states it; null if none. */
export function simulationWarning(summary) {
  const warnings = summary.warnings;
  if (!warnings?.message) return null;
  return h('div', { class: 'error', role: 'alert', dataset: { warning: 'simulation' } },
    h('strong', {}, 'Warning: '), warnings.message);
}

/** The headline figures as a definition list; each value carries data-figure and data-value. */
export function figuresList(summary) {
  return h('div', {},
    h('dl', { class: 'figures' },
      headlineFigures(summary).map(([key, label, value, text]) =>
        h('div', { class: 'figure' },
          h('dt', {}, label),
          h('dd', { dataset: { figure: key, value: value === null ? '' : String(value) } }, text)))),
    missingNotes(summary).map((note) => h('p', { class: 'hint' }, note)));
}

/**
 * A <figure> for the plot `name`: "Loading…" until `draw()` resolves with the node to show (or null: the page has
 * gone), else why it is missing (`missing` for a 404).
 */
function plotFrame(name, caption, draw, missing) {
  const holder = h('div', { class: 'plot-image' }, h('span', { class: 'muted' }, 'Loading…'));
  const node = h('figure', { class: 'plot', dataset: { plot: name } }, holder, h('figcaption', {}, caption));
  draw().then(
    (shown) => {
      if (shown) replace(holder, shown);
    },
    (error) => {
      node.dataset.missing = 'true';
      replace(holder, h('span', { class: 'muted' }, error.status === 404 ? missing : `Could not be loaded: ${error.message}`));
    },
  );
  return node;
}

/** A <figure> whose SVG is fetched with the bearer header and shown from an object URL (revoked on `signal`). */
export function plotFigure(jobId, name, caption, signal) {
  return plotFrame(name, caption, async () => {
    const svg = await api.plot(jobId, name);
    if (signal.aborted) return null;
    const url = URL.createObjectURL(svg);
    signal.addEventListener('abort', () => URL.revokeObjectURL(url));
    return h('img', { src: url, alt: caption });
  }, 'Not drawn for this evaluation (too few trials).');
}

/** A <figure> with a study's plot inlined as <svg> (fetched with the bearer header). */
export function studyPlotFigure(studyId, name, caption, signal) {
  return plotFrame(name, caption, async () => {
    const text = await api.studyPlot(studyId, name);
    return signal.aborted ? null : inlineSvg(text, caption);
  }, 'Not drawn for this study.');
}

/**
 * An SVG document (the plots matplotlib draws) as an <svg> node of this page, labelled `label`; without scripts,
 * foreign content or event handlers, which a plot has no use for.
 */
function inlineSvg(text, label) {
  const parsed = new DOMParser().parseFromString(text, 'image/svg+xml');
  const svg = parsed.documentElement;
  if (svg.localName !== 'svg' || parsed.getElementsByTagName('parsererror').length) {
    throw new Error('the plot is not an SVG image');
  }
  for (const node of [...svg.querySelectorAll('script, foreignObject')]) node.remove();
  for (const node of [svg, ...svg.querySelectorAll('*')]) {
    for (const { name, value } of [...node.attributes]) {
      if (/^on/i.test(name) || /^\s*javascript:/i.test(value)) node.removeAttribute(name);
    }
  }
  svg.setAttribute('role', 'img');
  svg.setAttribute('aria-label', label);
  return document.importNode(svg, true);
}
