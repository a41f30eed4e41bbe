// One job: status and live progress (polled until it ends), cancel, its error; for a succeeded evaluation
// its results: headline figures, downloads, the replay, plots and the sortable per-trial table.

import { api } from '../api.js';
import { h, keepFocus, replace } from '../dom.js';
import { dateTime, shortId } from '../format.js';
import { describeJob, isActive } from '../progress.js';
import { PLOTS, figuresList, plotFigure, simulationWarning } from '../results.js';
import { actionButton, follow, notice } from '../ui.js';
import { cancelButton, downloadButtons, metricsLine, progressBlock, statusBadge } from '../widgets.js';
import { trialsTable } from './trials.js';

const POLL_S = 1.5;
const DOWNLOADS = [
  ['report.pdf', 'Report (PDF)', 'report.pdf'],
  ['report.html', 'Report (HTML)', 'report.html'],
  ['trials.csv', 'Trials (CSV)', 'trials.csv'],
  ['trajectories', 'Trajectories (NumPy .npz)', 'trajectories.npz'],
];

export async function renderJob(root, { params: [jobId], signal }) {
  const heading = h('h1', {}, `Job ${shortId(jobId)}`);
  const overview = h('section', { class: 'card', 'aria-label': 'Status' }, h('p', { class: 'muted' }, 'Loading…'));
  const results = h('div', { class: 'results' });
  root.append(h('p', { class: 'crumbs' }, h('a', { href: '#/jobs' }, '← All jobs')), heading, overview, results);

  let job;
  try {
    job = await api.job(jobId);
  } catch (error) {
    replace(overview, h('p', { class: 'error', role: 'alert' }, error.message));
    return;
  }
  if (signal.aborted) return;
  heading.textContent = `${job.kind === 'evaluate' ? 'Evaluation' : 'Training'} ${shortId(job.id)}`;
  document.title = `${heading.textContent} · simuser`;

  const showResults = (current) => {
    if (current.kind === 'evaluate' && current.status === 'succeeded') renderResults(results, current, signal);
  };
  follow(job, {
    load: () => api.job(jobId),
    show: (current, refresh) => keepFocus(overview, () => replace(overview, ...overviewOf(current, refresh))),
    active: isActive,
    onEnd: (current) => {
      notice(`Job ${shortId(current.id)} ${current.status}.`);
      showResults(current);
    },
    intervalS: POLL_S,
    signal,
    what: "The job's status",
  });
  showResults(job);
}

function overviewOf(job, refresh) {
  const facts = [
    ['What', describeJob(job)],
    ['Submitted', dateTime(job.created_at)],
    ['Started', dateTime(job.started_at)],
    ['Finished', dateTime(job.finished_at)],
    ['Attempts', String(job.attempts)],
  ];
  const actions = [];
  if (isActive(job) && job.status !== 'cancelling') {
    actions.push(cancelButton('Cancel job', `Job ${shortId(job.id)}`, {
      cancel: () => api.cancelJob(job.id),
      refresh,
      attributes: { dataset: { focusKey: 'cancel' } },
    }));
  }
  if (job.kind === 'train' && job.status === 'succeeded') {
    actions.push(h('a', { class: 'button primary', href: `#/jobs/new?user=${job.id}` }, 'Evaluate this user'));
  }
  return [
    h('div', { class: 'status-row' }, statusBadge(job.status), progressBlock(job)),
    job.status === 'failed' ? h('p', { class: 'error', role: 'alert', dataset: { testid: 'job-error' } }, `This job failed: ${job.error ?? 'no reason was recorded'}`) : null,
    metricsLine(job),
    h('dl', { class: 'facts' }, facts.map(([term, value]) => [h('dt', {}, term), h('dd', {}, value)])),
    h('details', {}, h('summary', {}, 'Configuration'), h('pre', { class: 'config' }, JSON.stringify(job.config, null, 2))),
    actions.length ? h('div', { class: 'actions' }, actions) : null,
  ];
}

async function renderResults(container, job, signal) {
  const figures = h('section', { class: 'card', 'aria-labelledby': 'figures-heading' },
    h('h2', { id: 'figures-heading' }, 'Results'), h('p', { class: 'muted' }, 'Loading the summary…'));
  const replayPanel = h('section', { class: 'card replay', 'aria-labelledby': 'replay-heading', hidden: true });
  replace(container, figures, replayPanel);
  let summary;
  try {
    summary = await api.summary(job.id);
  } catch (error) {
    replace(figures, h('h2', { id: 'figures-heading' }, 'Results'), h('p', { class: 'error', role: 'alert' }, error.message));
    return;
  }
  if (signal.aborted) return;
  const downloads = downloadButtons(DOWNLOADS, (file, name) => api.download(job.id, file, `simuser-${shortId(job.id)}-${name}`));
  const replayButton = actionButton('Replay in 3D', () => openReplay(replayPanel, job, replayButton), { class: 'primary', dataset: { action: 'replay' } });
  replace(figures,
    h('h2', { id: 'figures-heading' }, 'Results'),
    h('p', { class: 'muted' }, `${summary.episodes} episodes of ${summary.user} at ${summary.rate_hz} Hz, ${summary.variant} targets, seed ${summary.seed}.`),
    simulationWarning(summary),
    figuresList(summary),
    h('div', { class: 'actions' },
      replayButton,
      h('a', { class: 'button', href: `#/compare?a=${job.id}` }, 'Compare with another evaluation')),
    h('h3', {}, 'Downloads'),
    downloads);
  container.append(
    h('section', { class: 'card', 'aria-labelledby': 'plots-heading' },
      h('h2', { id: 'plots-heading' }, 'Plots'),
      h('div', { class: 'plots' }, PLOTS.map(([name, caption]) => plotFigure(job.id, name, caption, signal)))),
    h('section', { class: 'card', 'aria-labelledby': 'trials-heading' },
      h('h2', { id: 'trials-heading' }, 'Trials'),
      await trialsTable(job.id)));
}

/** Ask the API for a viewer of this evaluation and show it in the page (and offer it in a tab of its own). */
async function openReplay(panel, job, button) {
  panel.hidden = false;
  replace(panel, h('h2', { id: 'replay-heading' }, 'Replay'), h('p', { class: 'muted', role: 'status' }, 'Starting the viewer…'));
  let url;
  try {
    ({ url } = await api.replay(job.id));
  } catch (error) {
    const missing = error.status === 404 && /^not found$/i.test(error.message);
    replace(panel,
      h('h2', { id: 'replay-heading' }, 'Replay'),
      h('p', { class: 'error', role: 'alert', dataset: { testid: 'replay-error' } },
        missing ? 'This server has no replay viewer (POST /api/v1/jobs/{id}/replay answered 404).' : `The replay could not be started: ${error.message}`));
    return;
  }
  const frame = h('iframe', { src: url, title: `3D replay of evaluation ${shortId(job.id)}`, class: 'replay-frame', allow: 'fullscreen' });
  replace(panel,
    h('div', { class: 'title-row' },
      h('h2', { id: 'replay-heading' }, 'Replay'),
      h('div', { class: 'actions' },
        h('a', { class: 'button', href: url, target: '_blank', rel: 'noopener' }, 'Open in a new tab'),
        h('button', { type: 'button', onclick: () => { panel.hidden = true; replace(panel); button.focus(); } }, 'Close the replay'))),
    frame);
  panel.scrollIntoView({ behavior: 'smooth', block: 'start' });
}
