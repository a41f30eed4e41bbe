// What every view may call: page changes, short notices, confirmations.

import { h } from './dom.js';

let noticeTimer = null;

/** A short message in the live region (read out by screen readers), gone after a while. */
export function notice(message) {
  const box = document.getElementById('notice');
  box.textContent = message;
  box.classList.add('visible');
  clearTimeout(noticeTimer);
  noticeTimer = setTimeout(() => box.classList.remove('visible'), 6000);
}

/** Go to a hash route, e.g. navigate('/jobs/<id>'); the same route again renders it anew. */
export function navigate(path) {
  const target = `#${path}`;
  if (window.location.hash === target) window.dispatchEvent(new HashChangeEvent('hashchange'));
  else window.location.hash = target;
}

/**
 * Ask before something that cannot be undone, in a modal <dialog> (focus stays inside it, Escape cancels).
 * Resolves true when the user confirms.
 */
export function confirmAction({ title, message, confirmLabel }) {
  return new Promise((resolve) => {
    const dialog = h('dialog', { class: 'confirm', 'aria-labelledby': 'confirm-title' },
      h('h2', { id: 'confirm-title' }, title),
      h('p', {}, message),
      h('form', { method: 'dialog', class: 'actions' },
        h('button', { type: 'submit', value: 'cancel', autofocus: true }, 'Keep it'),
        h('button', { type: 'submit', value: 'confirm', class: 'danger' }, confirmLabel)));
    dialog.addEventListener('close', () => {
      resolve(dialog.returnValue === 'confirm');
      dialog.remove();
    });
    document.body.append(dialog);
    dialog.showModal();
  });
}

/** A button that runs `action` once at a time: disabled and marked busy while it runs. */
export function actionButton(label, action, attributes = {}) {
  const button = h('button', { type: 'button', ...attributes }, label);
  button.addEventListener('click', async () => {
    if (button.disabled) return;
    button.disabled = true;
    button.setAttribute('aria-busy', 'true');
    try {
      await action(button);
    } finally {
      button.disabled = false;
      button.removeAttribute('aria-busy');
    }
  });
  return button;
}

/** Repeat `task` every `intervalS` seconds until `signal` aborts; a failed run is reported and polling goes on. */
export function poll(task, intervalS, signal, onError = () => {}) {
  let timer = null;
  const run = async () => {
    if (signal.aborted) return;
    try {
      await task();
    } catch (error) {
      onError(error);
    }
    if (!signal.aborted) timer = setTimeout(run, intervalS * 1000);
  };
  signal.addEventListener('abort', () => clearTimeout(timer));
  timer = setTimeout(run, intervalS * 1000);
}

/**
 * Follow something that runs until it ends (a job, a study), from its first answer `first`: `show(it, refresh)`
 * now and after each `load()` (every `intervalS` seconds while `active(it)`; `refresh` loads it at once), and
 * `onEnd(it)` when a load finds it ended. A failed load is noticed as "`what` could not be updated".
 */
export function follow(first, { load, show, active, onEnd, intervalS, signal, what }) {
  let current = first;
  const refresh = async () => {
    const wasActive = active(current);
    current = await load();
    if (signal.aborted) return;
    show(current, refresh);
    if (wasActive && !active(current)) onEnd(current);
  };
  show(current, refresh);
  if (!active(current)) return;
  const stop = new AbortController();
  signal.addEventListener('abort', () => stop.abort());
  poll(async () => {
    await refresh();
    if (!active(current)) stop.abort();
  }, intervalS, stop.signal, (error) => notice(`${what} could not be updated: ${error.message}`));
}
