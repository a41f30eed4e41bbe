// Building DOM nodes without HTML strings, so that text from the API is never parsed as markup.

/**
 * An element: h('button', {type: 'button', onclick: fn, class: 'primary'}, 'Save').
 * Attributes whose value is null, undefined or false are left out; `on*` functions become listeners;
 * children are nodes, strings (as text) or arrays of them; null and false children are skipped.
 */
export function h(tag, attributes = {}, ...children) {
  const element = document.createElement(tag);
  for (const [name, value] of Object.entries(attributes ?? {})) {
    if (value === null || value === undefined || value === false) continue;
    if (name.startsWith('on') && typeof value === 'function') {
      element.addEventListener(name.slice(2), value);
    } else if (name === 'dataset') {
      Object.assign(element.dataset, value);
    } else if (name === 'value' || name === 'checked' || name === 'selected') {
      element[name] = value;
    } else {
      element.setAttribute(name, value === true ? '' : String(value));
    }
  }
  append(element, children);
  return element;
}

/** Append children (nodes, strings, nested arrays; null and false skipped) to `parent`. */
export function append(parent, children) {
  for (const child of [children].flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    parent.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return parent;
}

/** Replace everything in `parent` with `children`. */
export function replace(parent, ...children) {
  parent.replaceChildren();
  return append(parent, children);
}

let nextId = 0;

/** A document-unique id for pairing labels, hints and errors with their inputs. */
export function uniqueId(prefix) {
  nextId += 1;
  return `${prefix}-${nextId}`;
}

/**
 * A labelled form field: the label, the control, an optional hint and a slot for its error,
 * wired with `for`, `aria-describedby` and `aria-invalid`.
 */
export function field(labelText, control, { hint = null, name = null } = {}) {
  const id = control.id || uniqueId('field');
  control.id = id;
  const hintNode = hint ? h('p', { class: 'hint', id: `${id}-hint` }, hint) : null;
  const errorNode = h('p', { class: 'field-error', id: `${id}-error`, hidden: true });
  control.setAttribute('aria-describedby', [hintNode?.id, errorNode.id].filter(Boolean).join(' '));
  const wrapper = h('div', { class: 'field', dataset: name ? { field: name } : {} },
    h('label', { for: id }, labelText), control, hintNode, errorNode);
  wrapper.showError = (message) => {
    errorNode.textContent = message ?? '';
    errorNode.hidden = !message;
    if (message) control.setAttribute('aria-invalid', 'true');
    else control.removeAttribute('aria-invalid');
  };
  // An error stands until the value changes.
  control.addEventListener('input', () => wrapper.showError(null));
  return wrapper;
}

/**
 * Re-render `container` with `render()` and give focus back to the element with the same `data-focus-key`,
 * so that polling does not take the keyboard focus away.
 */
export function keepFocus(container, render) {
  const focused = document.activeElement;
  const key = container.contains(focused) ? focused?.dataset?.focusKey : null;
  render();
  if (key) container.querySelector(`[data-focus-key="${CSS.escape(key)}"]`)?.focus();
}
