"""Check records as a Parquet table, for campaigns too large for records inline in JSON.

Written in batches as the records stream in (the writer never holds more than one batch) and
read back as the JSON form of :meth:`validation.records.CheckRecord.to_json`. The text columns
are dictionary-encoded by Parquet, so a campaign's repeated stage, element and tolerance texts
cost little; values that are not plain text (expected, measured, tolerance, extra) are stored
as their JSON text.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Iterator

import pyarrow as pa
import pyarrow.parquet as pq

TEXT_FIELDS = ("name", "stage", "element", "verdict", "message", "scenario")
JSON_FIELDS = ("expected", "measured", "tolerance", "extra")
SCHEMA = pa.schema([*((name, pa.string()) for name in TEXT_FIELDS), ("fmu_check", pa.bool_()),
                    *((name, pa.string()) for name in JSON_FIELDS)])
BATCH_RECORDS = 10_000


class RecordTableWriter:
    """Append records (JSON dicts) to a Parquet file, one row group per batch.

    Parameters
    ----------
    path : Path
        The file; written under a temporary name and renamed by :meth:`close`, so a reader
        never sees a partial table.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.partial = self.path.with_name(f".{self.path.name}.partial")
        self.writer = pq.ParquetWriter(self.partial, SCHEMA)
        self.batch: list[dict] = []
        self.count = 0

    def add(self, record: dict) -> None:
        """Append one record (the dict of ``CheckRecord.to_json``)."""
        self.batch.append(record)
        self.count += 1
        if len(self.batch) >= BATCH_RECORDS:
            self._flush()

    def _flush(self) -> None:
        if not self.batch:
            return
        columns = {name: [r.get(name, "") for r in self.batch] for name in TEXT_FIELDS}
        columns["fmu_check"] = [bool(r.get("fmu_check", True)) for r in self.batch]
        columns.update({name: [json.dumps(r.get(name)) for r in self.batch] for name in JSON_FIELDS})
        self.writer.write_table(pa.table(columns, schema=SCHEMA))
        self.batch = []

    def close(self) -> None:
        """Write the last batch and move the file into place."""
        self._flush()
        self.writer.close()
        self.partial.replace(self.path)


def read_record_table(path: Path) -> Iterator[dict]:
    """The records of a table written by :class:`RecordTableWriter`, batch by batch.

    Raises
    ------
    OSError, pyarrow.ArrowInvalid
        When the file is missing or not such a table.
    """
    parquet = pq.ParquetFile(path)
    missing = [name for name in SCHEMA.names if name not in parquet.schema_arrow.names]
    if missing:
        raise pa.ArrowInvalid(f"{path}: not a record table (columns {', '.join(missing)} missing)")
    for batch in parquet.iter_batches(batch_size=BATCH_RECORDS):
        columns = batch.to_pydict()
        for index in range(batch.num_rows):
            record = {name: columns[name][index] for name in (*TEXT_FIELDS, "fmu_check")}
            record.update({name: json.loads(columns[name][index]) for name in JSON_FIELDS})
            yield record
