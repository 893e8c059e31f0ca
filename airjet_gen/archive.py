"""Reproducible zip archives (FMUs, SSP packages): fixed dates and modes, written whole or not at all."""

from __future__ import annotations

import zipfile
from pathlib import Path

__all__ = ["zip_entries", "zip_folder"]


def zip_entries(archive: Path, entries) -> Path:
    """Write ``entries`` ((name in the archive, bytes) pairs, in order) to ``archive`` through a temporary name."""
    tmp = archive.with_name(archive.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries:
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, data)
    tmp.replace(archive)  # never leave a half-written archive behind
    return archive


def zip_folder(folder: Path, archive: Path) -> Path:
    """Every file under ``folder`` (sorted, paths relative to it) into ``archive``."""
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    return zip_entries(archive, ((str(p.relative_to(folder)), p.read_bytes()) for p in files))
