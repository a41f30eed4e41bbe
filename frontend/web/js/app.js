// The single-page app: hash routes, the signed-in state, and one view at a time in <main>.

import { api, clearToken, getToken, setToken, setUnauthorizedHandler } from './api.js';
import { h, replace } from './dom.js';
import { renderCompare } from './views/compare.js';
import { renderDevices } from './views/devices.js';
import { renderJob } from './views/job.js';
import { renderJobs } from './views/jobs.js';
import { renderNewJob } from './views/new-job.js';
import { renderNewStudy } from './views/new-study.js';
import { renderSignIn } from './views/sign-in.js';
import { renderStudies } from './views/studies.js';
import { renderStudy } from './views/study.js';
import { navigate, notice } from './ui.js';

const main = document.getElementById('main');
const nav = document.getElementById('nav');
const account = document.getElementById('account');
const accountName = document.getElementById('account-name');

/** Routes: a pattern on the hash path, the nav section it belongs to, and its view. */
const ROUTES = [
  [/^\/devices$/, 'devices', renderDevices],
  [/^\/jobs\/new$/, 'new', renderNewJob],
  [/^\/jobs$/, 'jobs', renderJobs],
  [/^\/jobs\/([0-9a-f-]{36})$/i, 'jobs', renderJob],
  [/^\/studies\/new$/, 'studies', renderNewStudy],
  [/^\/studies$/, 'studies', renderStudies],
  [/^\/studies\/([0-9a-f-]{36})$/i, 'studies', renderStudy],
  [/^\/compare$/, 'compare', renderCompare],
];

/** Aborted when the page changes: views stop their polling and late answers land nowhere. */
let viewController = null;
let currentUser = null;

function parseHash() {
  const raw = window.location.hash.replace(/^#/, '') || '/jobs';
  const [path, search = ''] = raw.split('?');
  return { path, query: new URLSearchParams(search) };
}

function showSignedIn(user) {
  currentUser = user;
  accountName.textContent = user?.name ?? '';
  account.hidden = !user;
  nav.hidden = !user;
}

function signOut(message = 'Signed out.') {
  clearToken();
  showSignedIn(null);
  navigate('/signin');
  notice(message);
}

function notFound(root) {
  root.append(
    h('h1', {}, 'Page not found'),
    h('p', {}, 'There is no such page. ', h('a', { href: '#/jobs' }, 'Go to your jobs.')),
  );
}

async function route() {
  viewController?.abort();
  viewController = null;
  const { path, query } = parseHash();
  if (!getToken()) {
    showSignedIn(null);
    if (path !== '/signin') window.history.replaceState(null, '', '#/signin');
    show(renderSignIn, { onSignedIn: signedIn }, null);
    return;
  }
  if (path === '/signin') return navigate('/jobs');
  if (!currentUser) {
    try {
      showSignedIn(await api.me());
    } catch (error) {
      // A 401 signs out through the handler; anything else is shown.
      if (error.status !== 401) replace(main, h('p', { class: 'error', role: 'alert' }, error.message));
      return;
    }
  }
  for (const [pattern, section, view] of ROUTES) {
    const match = pattern.exec(path);
    if (match) {
      show(view, { params: match.slice(1), query, user: currentUser }, section);
      return;
    }
  }
  show(notFound, {}, null);
}

/**
 * Render `view(root, context)` into a fresh container in <main>, mark its nav link, and move focus to its
 * heading (views render their <h1> before their first await) for keyboard and screen-reader users.
 */
function show(view, context, section) {
  for (const link of nav.querySelectorAll('a')) {
    if (link.dataset.section === section) link.setAttribute('aria-current', 'page');
    else link.removeAttribute('aria-current');
  }
  viewController = new AbortController();
  const root = h('div', { class: 'view' });
  replace(main, root);
  const rendering = view(root, { ...context, signal: viewController.signal });
  const heading = root.querySelector('h1');
  if (heading) {
    document.title = `${heading.textContent} · simuser`;
    // A view may have focused its first field itself.
    if (!root.contains(document.activeElement)) {
      heading.tabIndex = -1;
      heading.focus({ preventScroll: true });
    }
  }
  Promise.resolve(rendering).catch((error) => {
    root.append(h('p', { class: 'error', role: 'alert' }, `This page could not be shown: ${error.message}`));
  });
}

function signedIn(user, token) {
  setToken(token);
  showSignedIn(user);
  notice(`Signed in as ${user.name}.`);
  navigate('/jobs');
}

// Only a stored token can have run out; a token being tried at sign-in shows its error there.
setUnauthorizedHandler(() => {
  if (getToken()) signOut('Your token is no longer accepted; sign in again.');
});
document.getElementById('sign-out').addEventListener('click', () => signOut());
window.addEventListener('hashchange', route);
route();
