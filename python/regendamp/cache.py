"""The keyed cache of a results folder (`Store.cache`): the finished parts of an
interrupted command, each verified before use."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .atomic import open_regular, temporary
from .errors import DamagedTable, InvalidInput

log = logging.getLogger("regendamp")


class Cache:
    """Keyed entries, one Parquet file each, that carry their key, schema name, row count
    and a checksum of their content in the file's metadata; `load` verifies all of them."""

    META = b"regendamp"

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def _path(self, key: str) -> Path:
        return self.folder / f"{key}.parquet"

    @staticmethod
    def checksum(df: Any) -> str:
        import pandas as pd

        h = hashlib.sha256(",".join(map(str, df.columns)).encode())
        h.update(pd.util.hash_pandas_object(df, index=False).to_numpy().tobytes())
        return h.hexdigest()

    def load(
        self, key: str, table: str | None = None, rows: int | None = None, context: Mapping[str, float] | None = None
    ) -> Any:
        """The entry `key` if it is whole and is what it says (else None, with a note, and
        the entry removed)."""
        import pyarrow.parquet as pq

        from . import schema

        p = self._path(key)
        if not p.is_file() and not p.is_symlink():
            return None
        try:
            with open_regular(p) as f:  # not a FIFO, device or link put in its place
                t = pq.read_table(f)
            meta = json.loads((t.schema.metadata or {})[self.META])
            df = t.to_pandas()
            if meta.get("key") != key:
                raise DamagedTable(f"it was made for key {meta.get('key')!r}")
            if meta.get("table") != table:
                raise DamagedTable(f"it holds {meta.get('table')!r}, not {table!r}")
            if meta.get("rows") != len(df) or (rows is not None and len(df) != rows):
                raise DamagedTable(f"it has {len(df)} rows; {rows if rows is not None else meta.get('rows')} expected")
            if meta.get("checksum") != self.checksum(df):
                raise DamagedTable("its content does not match its checksum")
            if table is not None:
                df = schema.table(table).check(df, context=context, where=f"cache entry {p.name}")
        except Exception as exc:
            reason = str(exc) if isinstance(exc, DamagedTable) else f"it cannot be read ({type(exc).__name__})"
            log.warning("cache entry %s is not usable (%s); recomputing it", p, reason)
            p.unlink(missing_ok=True)
            return None
        return df

    def save(self, key: str, df: Any, table: str | None = None) -> None:
        """Store `df` as entry `key` (atomically; an existing entry is replaced)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        t = pa.Table.from_pandas(df, preserve_index=False)
        meta = {"key": key, "table": table, "rows": len(df), "checksum": self.checksum(df)}
        t = t.replace_schema_metadata({**(t.schema.metadata or {}), self.META: json.dumps(meta).encode()})
        target = self._path(key)
        try:
            # The cache's folders, inside a results folder that exists (never made again here).
            for folder in (self.folder.parent, self.folder):
                folder.mkdir(exist_ok=True)
            tmp = temporary(target)
        except OSError as exc:
            raise InvalidInput(f"cannot write the cache entry {target}: {exc.strerror or exc}") from None
        try:
            pq.write_table(t, tmp)
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)

    def remove(self, key: str) -> None:
        self._path(key).unlink(missing_ok=True)

    def clear(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
