// trials.csv: parsing (simple CSV: no quoted commas, as sim.evaluation writes it) and sorting rows.

/** {columns, rows}: rows as arrays of numbers where a cell is numeric, else strings. */
export function parseCsv(text) {
  const lines = text.split(/\r?\n/).filter((line) => line.length > 0);
  if (lines.length === 0) return { columns: [], rows: [] };
  const columns = lines[0].split(',');
  const rows = lines.slice(1).map((line) =>
    line.split(',').map((cell) => {
      const value = Number(cell);
      return cell.trim() !== '' && Number.isFinite(value) ? value : cell;
    }),
  );
  return { columns, rows };
}

/** A sorted copy of `rows` by column `index`, ascending or descending; numbers before text, stable. */
export function sortRows(rows, index, ascending = true) {
  const direction = ascending ? 1 : -1;
  return rows
    .map((row, order) => ({ row, order }))
    .sort((a, b) => {
      const x = a.row[index];
      const y = b.row[index];
      let compared;
      if (typeof x === 'number' && typeof y === 'number') compared = x - y;
      else if (typeof x === 'number') compared = -1;
      else if (typeof y === 'number') compared = 1;
      else compared = String(x).localeCompare(String(y));
      return compared * direction || a.order - b.order;
    })
    .map(({ row }) => row);
}
