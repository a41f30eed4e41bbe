// Devices: upload (drag and drop or file picker, with upload progress), list with previews, delete.

import { api, uploadDevice } from '../api.js';
import { field, h, replace } from '../dom.js';
import { bytes, dateTime, number, plural } from '../format.js';
import { actionButton, confirmAction, navigate, notice } from '../ui.js';
import { validateDeviceFile } from '../validate.js';

export async function renderDevices(root, { signal }) {
  const list = h('ul', { class: 'device-list', 'aria-label': 'Your devices' });
  const refresh = () => showDevices(list, signal, refresh);
  root.append(
    h('h1', {}, 'Devices'),
    h('p', { class: 'lead' }, 'Upload the MuJoCo model (MJCF) of the interface to evaluate: one .xml file, or a .zip of the model folder with its meshes and textures. Sites whose names start with "target" become the targets to point at.'),
    uploader(refresh),
    h('h2', {}, 'Your devices'),
    list,
  );
  await refresh();
}

function uploader(onUploaded) {
  const input = h('input', { type: 'file', id: 'device-file', accept: '.xml,.zip', class: 'visually-hidden' });
  const nameInput = h('input', { type: 'text', maxlength: 200, autocomplete: 'off' });
  const progress = h('progress', { max: 1, value: 0, hidden: true, 'aria-label': 'Upload progress' });
  const status = h('p', { class: 'upload-status', role: 'status' });
  const errorBox = h('p', { class: 'error', role: 'alert', hidden: true, dataset: { testid: 'upload-error' } });
  const zone = h('div', { class: 'drop-zone' },
    h('p', {}, 'Drop a device file here, or'),
    h('label', { class: 'button', for: input.id }, 'Choose a file…'),
    input);

  const upload = async (file) => {
    errorBox.hidden = true;
    const problem = validateDeviceFile(file);
    if (problem) {
      showError(problem);
      return;
    }
    progress.hidden = false;
    progress.value = 0;
    status.textContent = `Uploading ${file.name}…`;
    zone.classList.add('busy');
    try {
      const device = await uploadDevice(file, {
        name: nameInput.value.trim() || null,
        onProgress: (fraction) => {
          progress.value = fraction;
          // Once every byte is out the server checks the model with the simulator, which takes a moment.
          status.textContent = fraction < 1 ? `Uploading ${file.name}: ${Math.round(fraction * 100)} %` : `Checking ${file.name} with the simulator…`;
        },
      });
      status.textContent = `${device.name} was uploaded and checked: ${plural(device.summary.sites.length, 'site')}, ${plural(device.summary.bodies, 'body', 'bodies')}.`;
      nameInput.value = '';
      notice(`Device ${device.name} uploaded.`);
      await onUploaded();
    } catch (error) {
      showError(`${file.name} was not accepted: ${error.message}`);
    } finally {
      progress.hidden = true;
      zone.classList.remove('busy');
      input.value = '';
    }
  };
  const showError = (message) => {
    status.textContent = '';
    errorBox.textContent = message;
    errorBox.hidden = false;
  };

  input.addEventListener('change', () => {
    if (input.files.length) upload(input.files[0]);
  });
  zone.addEventListener('dragover', (event) => {
    event.preventDefault();
    zone.classList.add('dragging');
  });
  zone.addEventListener('dragleave', () => zone.classList.remove('dragging'));
  zone.addEventListener('drop', (event) => {
    event.preventDefault();
    zone.classList.remove('dragging');
    const files = event.dataTransfer?.files ?? [];
    if (files.length !== 1) {
      showError('Drop one file: an .xml, or a .zip of the model folder.');
      return;
    }
    upload(files[0]);
  });

  return h('section', { class: 'card', 'aria-labelledby': 'upload-heading' },
    h('h2', { id: 'upload-heading' }, 'Upload a device'),
    field('Name (optional)', nameInput, { hint: "Defaults to the model's file name." }),
    zone, progress, status, errorBox);
}

async function showDevices(list, signal, refresh) {
  let devices;
  try {
    devices = await api.devices();
  } catch (error) {
    replace(list, h('li', { class: 'error', role: 'alert' }, `Your devices could not be loaded: ${error.message}`));
    return;
  }
  if (signal.aborted) return;
  if (!devices.length) {
    replace(list, h('li', { class: 'empty' }, 'No devices yet. Upload one above.'));
    return;
  }
  replace(list, ...devices.map((device) => deviceCard(device, signal, refresh)));
}

function deviceCard(device, signal, refresh) {
  const { summary } = device;
  const preview = h('div', { class: 'preview' }, h('span', { class: 'muted' }, 'Loading preview…'));
  loadPreview(device, preview, signal);
  const remove = actionButton('Delete…', async () => {
    const confirmed = await confirmAction({
      title: `Delete ${device.name}?`,
      message: 'The device file and its preview are deleted. Jobs that used it keep their results.',
      confirmLabel: 'Delete device',
    });
    if (!confirmed) return;
    try {
      await api.deleteDevice(device.id);
      notice(`Device ${device.name} deleted.`);
      await refresh();
    } catch (error) {
      notice(`${device.name} could not be deleted: ${error.message}`);
    }
  }, { class: 'danger', 'aria-label': `Delete ${device.name}` });
  const size = summary.bbox_max_m.map((high, axis) => high - summary.bbox_min_m[axis]);
  return h('li', { class: 'card device', dataset: { deviceId: device.id } },
    preview,
    h('div', { class: 'device-facts' },
      h('h3', {}, device.name),
      h('dl', { class: 'facts' },
        h('dt', {}, 'File'), h('dd', {}, `${device.filename} (${bytes(device.size_bytes)})`),
        h('dt', {}, 'Uploaded'), h('dd', {}, dateTime(device.created_at)),
        h('dt', {}, 'Contents'), h('dd', {}, [plural(summary.bodies, 'body', 'bodies'), plural(summary.geoms, 'geom'), plural(summary.joints, 'joint'), plural(summary.meshes, 'mesh', 'meshes')].join(', ')),
        h('dt', {}, 'Size'), h('dd', {}, `${size.map((metres) => number(metres * 100, 1)).join(' × ')} cm`),
        h('dt', {}, 'Sites'), h('dd', {}, summary.sites.length ? summary.sites.join(', ') : 'none'),
        h('dt', {}, 'Elements'), h('dd', { dataset: { testid: 'elements' } }, elementsText(summary.elements ?? []))),
      h('div', { class: 'actions' },
        h('button', { type: 'button', onclick: () => navigate(`/jobs/new?device=${device.id}`) }, 'Evaluate on this device'),
        (summary.elements ?? []).some((element) => element.kind !== 'display')
          ? h('button', { type: 'button', onclick: () => navigate(`/jobs/new?kind=train&device=${device.id}`) }, 'Train a user on this device')
          : null,
        remove)));
}

/** The device's interactive elements by kind: "2 buttons (button_ok, button_cancel), 1 display (display_main)". */
export function elementsText(elements) {
  if (!elements.length) return 'none (name joints button*, switch*, knob*, slider*, stick* to operate them)';
  const byKind = new Map();
  for (const element of elements) byKind.set(element.kind, [...(byKind.get(element.kind) ?? []), element.name]);
  return [...byKind].map(([kind, names]) => `${plural(names.length, kind, kind === 'switch' ? 'switches' : undefined)} (${names.join(', ')})`).join(', ');
}

async function loadPreview(device, container, signal) {
  try {
    const picture = await api.devicePreview(device.id);
    if (signal.aborted) return;
    const url = URL.createObjectURL(picture);
    signal.addEventListener('abort', () => URL.revokeObjectURL(url));
    replace(container, h('img', { src: url, alt: `Preview of ${device.name}`, width: 320, height: 240 }));
  } catch (error) {
    replace(container, h('span', { class: 'muted' }, error.status === 404 ? 'No preview' : `No preview: ${error.message}`));
  }
}
