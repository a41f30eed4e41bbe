// Numbers, times and sizes as the pages show them.

const DASH = '–';

export function percent(fraction, digits = 1) {
  return Number.isFinite(fraction) ? `${(fraction * 100).toFixed(digits)} %` : DASH;
}

export function number(value, digits = 3) {
  return Number.isFinite(value) ? value.toFixed(digits) : DASH;
}

export function integer(value) {
  return Number.isFinite(value) ? Math.round(value).toLocaleString('en') : DASH;
}

export function seconds(value, digits = 3) {
  return Number.isFinite(value) ? `${value.toFixed(digits)} s` : DASH;
}

/** A duration such as an ETA: "45 s", "12 min 5 s", "3 h 20 min". */
export function duration(totalSeconds) {
  if (!Number.isFinite(totalSeconds) || totalSeconds < 0) return DASH;
  const s = Math.round(totalSeconds);
  if (s < 60) return `${s} s`;
  if (s < 3600) return `${Math.floor(s / 60)} min ${s % 60} s`;
  return `${Math.floor(s / 3600)} h ${Math.floor((s % 3600) / 60)} min`;
}

export function bytes(size) {
  if (!Number.isFinite(size)) return DASH;
  if (size < 1024) return `${size} B`;
  if (size < 1024 * 1024) return `${(size / 1024).toFixed(1)} KiB`;
  return `${(size / 1024 / 1024).toFixed(1)} MiB`;
}

export function dateTime(iso) {
  if (!iso) return DASH;
  const date = new Date(iso);
  return Number.isNaN(date.getTime()) ? DASH : date.toLocaleString('en-GB', { dateStyle: 'medium', timeStyle: 'short' });
}

export function shortId(id) {
  return String(id).slice(0, 8);
}

/** "1 episode", "2 episodes": `count` with `word`, made plural (by -s, or `pluralWord`) unless it is 1. */
export function plural(count, word, pluralWord = `${word}s`) {
  return `${Number.isFinite(count) ? count.toLocaleString('en') : count} ${count === 1 ? word : pluralWord}`;
}
