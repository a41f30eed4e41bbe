// Sign in with an API token; it is checked with GET /me and kept in this browser tab's session only.

import { api } from '../api.js';
import { field, h } from '../dom.js';

export function renderSignIn(root, { onSignedIn }) {
  const input = h('input', { type: 'password', name: 'token', autocomplete: 'off', required: true, spellcheck: 'false' });
  const tokenField = field('API token', input, {
    hint: 'Create a user and its token on the server with: simuser users create NAME (the token is the last line it prints).',
  });
  const submit = h('button', { type: 'submit', class: 'primary' }, 'Sign in');
  const form = h('form', { class: 'card narrow', novalidate: true }, tokenField, h('div', { class: 'actions' }, submit));
  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    const token = input.value.trim();
    if (!token) {
      tokenField.showError('Paste your API token.');
      input.focus();
      return;
    }
    submit.disabled = true;
    tokenField.showError(null);
    try {
      onSignedIn(await api.me(token), token);
    } catch (error) {
      tokenField.showError(
        error.status === 401 ? 'This token is not valid (unknown or revoked). Check it and try again.' : error.message,
      );
      input.focus();
    } finally {
      submit.disabled = false;
    }
  });
  root.append(
    h('h1', {}, 'Sign in'),
    h('p', { class: 'lead' }, 'Evaluate a physical interface with a simulated, muscle-driven user before a study with people.'),
    form,
  );
  input.focus();
}
