"""Where the results go: DIR/results.csv (default) or DIR/results.parquet/ (a directory of part
files), appended batch by batch as results arrive.

Both stores survive a kill at any moment: a CSV batch is one write followed by flush and fsync,
and a torn last line (no newline) is cut off when the file is opened again; a Parquet part is
written to a temporary name and renamed into place. ``done_ids()`` is what ``--resume`` skips.
"""

from __future__ import annotations

import csv
import io
import math
import os

BOOL_COLUMNS = {"stayed_up", "settled"}
INT_COLUMNS = {"run_id", "point", "saturated_points"}
TEXT_COLUMNS = {"controller", "outcome", "error"}


def cell(value) -> str:
    """A result value as CSV text: shortest round-trip floats, true/false, empty for none."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def parse_cell(column: str, text: str, item_columns=()):
    if text == "":
        return None
    if column in BOOL_COLUMNS:
        return text == "true"
    if column in INT_COLUMNS:
        return int(text)
    if column in TEXT_COLUMNS or column in item_columns:
        return text
    return float(text)


class CsvStore:
    def __init__(self, directory: str, columns: list[str], item_columns=()):
        self.path = os.path.join(directory, "results.csv")
        self.columns = list(columns)
        self.item_columns = set(item_columns)
        self.repaired_bytes = 0
        self._file = None

    def _check_and_repair(self):
        """Cut a torn last line; check the header; return the run ids present."""
        with open(self.path, "rb+") as f:
            data = f.read()
            if data and not data.endswith(b"\n"):
                cut = data.rfind(b"\n") + 1
                self.repaired_bytes = len(data) - cut
                f.truncate(cut)
                data = data[:cut]
        text = data.decode()
        if not text:
            return None
        reader = csv.reader(io.StringIO(text))
        header = next(reader)
        if header != self.columns:
            raise SystemExit(f"sweep: {self.path} has the columns {header}, expected {self.columns}; "
                             f"it belongs to another sweep")
        k = self.columns.index("run_id")
        ids = []
        for row in reader:
            if len(row) != len(self.columns):
                raise SystemExit(f"sweep: {self.path}: a row with {len(row)} fields instead of "
                                 f"{len(self.columns)}: {row[:3]}")
            ids.append(int(row[k]))
        return ids

    def done_ids(self) -> list[int]:
        """Run ids already in the file (in file order); creates the file with its header."""
        ids = None
        if os.path.exists(self.path):
            ids = self._check_and_repair()
        if ids is None:
            with open(self.path, "w", newline="") as f:
                csv.writer(f, lineterminator="\n").writerow(self.columns)
                f.flush()
                os.fsync(f.fileno())
            ids = []
        return ids

    def append(self, rows: list[list]):
        if self._file is None:
            self._file = open(self.path, "a", newline="")
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for row in rows:
            w.writerow([cell(v) for v in row])
        self._file.write(buf.getvalue())
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self):
        if self._file is not None:
            self._file.close()
            self._file = None

    def read_all(self) -> list[dict]:
        with open(self.path, newline="") as f:
            reader = csv.reader(f)
            header = next(reader)
            out = []
            for row in reader:
                if len(row) == len(header):
                    out.append({c: parse_cell(c, v, self.item_columns) for c, v in zip(header, row)})
            return out


class ParquetStore:
    def __init__(self, directory: str, columns: list[str], item_columns=()):
        try:
            import pyarrow  # noqa: F401
            import pyarrow.parquet  # noqa: F401
        except ImportError:
            raise SystemExit("sweep: --format parquet needs pyarrow in the driver's Python "
                             "(pip install pyarrow); or use the default CSV") from None
        self.path = os.path.join(directory, "results.parquet")
        self.columns = list(columns)
        self.item_columns = set(item_columns)
        self.repaired_bytes = 0
        self._seq = 0

    def _schema(self):
        import pyarrow as pa

        fields = []
        for c in self.columns:
            if c in INT_COLUMNS:
                t = pa.int64()
            elif c in BOOL_COLUMNS:
                t = pa.bool_()
            elif c in TEXT_COLUMNS or c in self.item_columns:
                t = pa.string()
            else:
                t = pa.float64()
            fields.append(pa.field(c, t))
        return pa.schema(fields)

    def _parts(self):
        return sorted(n for n in os.listdir(self.path) if n.startswith("part-") and n.endswith(".parquet"))

    def done_ids(self) -> list[int]:
        import pyarrow.parquet as pq

        os.makedirs(self.path, exist_ok=True)
        for n in os.listdir(self.path):
            if n.endswith(".tmp"):
                os.remove(os.path.join(self.path, n))
        ids = []
        parts = self._parts()
        for n in parts:
            t = pq.read_table(os.path.join(self.path, n), columns=["run_id"])
            ids.extend(t.column("run_id").to_pylist())
        if parts:
            self._seq = int(parts[-1][5:-8])
        return ids

    def append(self, rows: list[list]):
        import pyarrow as pa
        import pyarrow.parquet as pq

        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v

        cols = {c: [clean(r[i]) for r in rows] for i, c in enumerate(self.columns)}
        table = pa.table(cols, schema=self._schema())
        self._seq += 1
        final = os.path.join(self.path, f"part-{self._seq:06d}.parquet")
        tmp = final + ".tmp"
        pq.write_table(table, tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, final)

    def close(self):
        pass

    def read_all(self) -> list[dict]:
        import pyarrow.parquet as pq

        out = []
        for n in self._parts():
            out.extend(pq.read_table(os.path.join(self.path, n)).to_pylist())
        return out


def open_store(directory: str, fmt: str, columns: list[str], item_columns=()):
    if fmt == "parquet":
        return ParquetStore(directory, columns, item_columns)
    return CsvStore(directory, columns, item_columns)
