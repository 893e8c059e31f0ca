"""Result files written whole: JSON and Parquet, each through a temporary file and a rename.

No physics; used by every study, sweep and command that writes a result.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from airjet_ctrl.errors import InputError

from .lifecycle import unique_temp

__all__ = ["write_json", "write_parquet", "require_parquet", "typed_cell"]


def write_json(path: Path, data) -> None:
    """Write JSON atomically (a temporary file unique to this process, then a rename)."""
    tmp = unique_temp(path)
    try:
        tmp.write_text(json.dumps(data, indent=2, allow_nan=True) + "\n")
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def require_parquet() -> None:
    """pyarrow is importable, or an InputError saying how to get it."""
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise InputError("--format parquet needs pyarrow: pip install 'airjet[parquet]' (or pip install pyarrow); "
                         "without it, --format csv") from None


def write_parquet(path: Path, rows: list[dict], columns: list[str], types: dict[str, str]) -> None:
    """``rows`` as a Parquet file: ``columns`` in order, each of its type (``int64``, ``float64``, ``bool``,
    ``string``; a missing value is null)."""
    require_parquet()
    import pyarrow as pa
    import pyarrow.parquet as pq

    kinds = {"int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_(), "string": pa.string()}
    schema = pa.schema([(c, kinds[types[c]]) for c in columns])
    table = pa.Table.from_pydict({c: [typed_cell(r.get(c), types[c]) for r in rows] for c in columns}, schema=schema)
    pq.write_table(table, path)


def typed_cell(value, kind: str):
    """A cell as its column's Python type (None for a missing value), from a row or from results.csv's text."""
    if value is None or value == "":
        return None
    if kind == "string":
        return str(value)
    if kind == "bool":
        return value if isinstance(value, bool) else {"True": True, "False": False}[value]
    if kind == "int64":
        if isinstance(value, str):
            try:
                return int(value)  # exact, seeds up to 2**63 - 1 included
            except ValueError:
                value = float(value)  # "nan": a run that did not finish
        return None if isinstance(value, float) and math.isnan(value) else int(value)
    return float(value)
