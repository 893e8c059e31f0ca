"""Policy files on disk: one format for every learning controller, read and written in one place.

A policy is an ``.npz`` (no pickle) holding the learner's tables and a JSON record
(``meta``): the format tag, the learner, its configuration, the sizes, the action coding,
what the controller is (``"controller"``: ``"tabular"`` for the semi-decentralized
controllers of :mod:`airjet_ctrl.tabular`, ``"local"`` for the fully decentralized ones of
:mod:`airjet_ctrl.local`; files written before the field existed are tabular) and a
SHA-256 checksum of the tables.  Writing is atomic (a temporary file, then a rename), so a
reader never meets a half-written policy.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import zipfile
from pathlib import Path

import numpy as np

from .controller import COMMAND_DELAYS, VALVE_COMMANDS
from .errors import FileFormatError
from .readers import finite_number, show

__all__ = ["POLICY_FORMAT", "MAX_POLICY_BYTES", "PolicyFileError", "checksum", "write_policy", "read_policy",
           "table_headers", "show", "controller_kind", "file_checksum", "record_errors", "reject_non_finite"]

POLICY_FORMAT = "airjet-policy/1"
#: the most a policy file's tables and record may hold, uncompressed (bytes).  The largest policy AirJet writes
#: (Q(lambda) on the conveying task's tiling) holds 32 MB; a file claiming more is refused before anything is read
MAX_POLICY_BYTES = 2**30
#: the kinds of controller a policy file can hold
KINDS = ("tabular", "local")


class PolicyFileError(FileFormatError):
    """A policy or checkpoint file is unreadable, corrupt or does not fit; the message says which."""


#: the command timings a record may hold, in words ("0, 1 or 2")
_DELAYS_TEXT = ", ".join(map(str, COMMAND_DELAYS[:-1])) + f" or {COMMAND_DELAYS[-1]}"


def checksum(arrays: dict) -> str:
    """SHA-256 over the tables (names, dtypes, shapes and bytes, in name order)."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def file_checksum(path: str | Path) -> str:
    """SHA-256 of a file's bytes (the provenance an exported controller carries)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_policy(path: str | Path, meta: dict, arrays: dict) -> None:
    """Write ``meta`` (completed with the format tag, the action coding and the checksum) and ``arrays``."""
    path = Path(path)
    # (np.ascontiguousarray would make a 0-d array, as hysteretic beta, 1-d: asarray keeps its shape)
    arrays = {k: np.ascontiguousarray(v) if np.ndim(v) else np.asarray(v) for k, v in arrays.items()}
    meta = {"format": POLICY_FORMAT, "actions": VALVE_COMMANDS.tolist(), **meta, "checksum": checksum(arrays)}
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "wb") as f:
        np.savez(f, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    tmp.replace(path)


def read_policy(path: str | Path) -> tuple[dict, dict]:
    """The record and the tables of a policy file, checked for format, checksum and action coding.

    Raises
    ------
    PolicyFileError
        The file is missing, not an ``.npz``, has no record, another format, tables that do not
        match the checksum, or another action coding.
    """
    path = Path(path)
    # a regular file, and every table's size from its header against the bytes the file holds: nothing allocated yet
    table_headers(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as exc:
        raise PolicyFileError(f"{path}: not a readable .npz policy file ({exc.__class__.__name__})") from exc
    try:
        meta = json.loads(str(data.pop("meta")))
    except (KeyError, ValueError, RecursionError):
        raise PolicyFileError(f"{path}: no policy record ('meta') in the file") from None
    if not isinstance(meta, dict):
        raise PolicyFileError(f"{path}: the policy record is a {type(meta).__name__}, expected a JSON object")
    if meta.get("format") != POLICY_FORMAT:
        raise PolicyFileError(f"{path}: format {meta.get('format')!r}, expected {POLICY_FORMAT!r}")
    if meta.get("checksum") != checksum(data):
        raise PolicyFileError(f"{path}: checksum mismatch, the file is corrupted")
    if meta.get("actions") != VALVE_COMMANDS.tolist():
        raise PolicyFileError(f"{path}: action coding {meta.get('actions')!r}, expected {VALVE_COMMANDS.tolist()}")
    kind = meta.get("controller", "tabular")
    if not isinstance(kind, str) or kind not in KINDS:
        raise PolicyFileError(f"{path}: controller {show(kind)}, expected one of {', '.join(KINDS)}")
    _check_provenance(path, meta)
    return meta, data


def _parameters_ok(values) -> bool:
    """A table of FMU parameter values: names, and numbers (finite) or booleans."""
    return isinstance(values, dict) and all(isinstance(k, str) and (isinstance(v, bool) or finite_number(v))
                                            for k, v in values.items())


def _check_provenance(path: Path, meta: dict) -> None:
    """The record's fields of provenance, which the commands read besides the tables (the task, the reading and its
    FMU parameters, the command timing, the training settings): each of its type when present."""
    def bad(field, expected):  # value: the field's, set just before
        raise PolicyFileError(f"{path}: {field} = {show(value)}: expected {expected}")

    for field in ("task", "learner", "algo", "layout", "decision_rule", "view_fingerprint"):
        value = meta.get(field)
        if field in meta and not isinstance(value, str):
            bad(field, "a name (a string)")
    for field in ("train_config", "reading"):
        value = meta.get(field)
        if field in meta and not isinstance(value, dict):
            bad(field, "a table (a JSON object)")
    value = meta.get("command_delay", 0)
    if isinstance(value, bool) or value not in COMMAND_DELAYS:
        bad("command_delay", f"{_DELAYS_TEXT} periods")
    reading = meta.get("reading") or {}
    for field, value in (("fmu_parameters", meta.get("fmu_parameters", {})),
                         ("reading.fmu_parameters", reading.get("fmu_parameters", {}))):
        if value and not _parameters_ok(value):
            bad(field, "a table of FMU parameter names and finite values")
    value = reading.get("reading")
    if value is not None and not isinstance(value, str):
        bad("reading.reading", "the reading's name")
    value = reading.get("choices", {})
    if not isinstance(value, dict):
        bad("reading.choices", "a table of the reading's open choices")
    value = (reading.get("choices") or {}).get("command_delay", 0)
    if isinstance(value, bool) or value not in COMMAND_DELAYS:
        bad("reading.choices.command_delay", f"{_DELAYS_TEXT} periods")
    for field in ("run", "episodes", "seed"):
        value = meta.get(field)
        if field in meta and (isinstance(value, bool) or not isinstance(value, int) or value < 0):
            bad(field, "a whole number >= 0")


def table_headers(path: str | Path, error: type[FileFormatError] = PolicyFileError,
                  what: str = "policy") -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Each table's shape and dtype, read from its ``.npy`` header alone, checked before any table is read.

    A header's shape times its item size must be the bytes the archive holds for it, the dtype
    plain numbers (booleans, integers, reals: no objects, complex, strings, dates or records), and the whole
    at most :data:`MAX_POLICY_BYTES`: so a file that
    claims 10^12 agents is refused here, with a message, instead of asking for 35 PiB.

    Raises
    ------
    PolicyFileError
        (or ``error``, for a file of another kind, ``what``): not a zip archive, a member that is not an ``.npy``
        table, a header that does not match its bytes, an object table, or too many bytes.
    """
    path = Path(path)
    if not path.is_file():  # a folder, a FIFO (which would block), a device (/dev/zero: endless)
        raise error(f"{path}: not a regular file; expected a {what} file (.npz)" if path.exists() else
                    f"{what} file {path} does not exist")
    tables = {}
    try:
        with zipfile.ZipFile(path) as z:
            members = z.infolist()
            total = sum(m.file_size for m in members)
            if total > MAX_POLICY_BYTES:
                raise error(f"{path}: the tables claim {total} bytes; a {what} file holds at most "
                            f"{MAX_POLICY_BYTES} (AirJet's largest holds 32 MB)")
            for m in members:
                name = m.filename[:-4] if m.filename.endswith(".npy") else None
                if name is None:
                    raise error(f"{path}: member {m.filename[:60]!r} is not an .npy table; expected an "
                                "archive written by numpy.savez")
                with z.open(m) as f:
                    version = np.lib.format.read_magic(f)
                    read = {(1, 0): np.lib.format.read_array_header_1_0,
                            (2, 0): np.lib.format.read_array_header_2_0}.get(version)
                    if read is None:
                        raise error(f"{path}: table {name}: .npy version {version}, expected 1.0 or 2.0")
                    shape, _, dtype = read(f)
                    held = m.file_size - f.tell()
                record = name == "meta" and dtype.kind == "U" and shape == ()  # the JSON record, one string
                if (dtype.kind not in "biuf" or dtype.fields is not None) and not record:  # objects, complex, dates
                    raise error(f"{path}: table {name} holds {dtype} values; a {what} file holds numbers only "
                                "(booleans, integers, reals)")
                claimed = math.prod(shape) * dtype.itemsize
                if claimed != held:
                    raise error(f"{path}: table {name}: its header claims shape {shape} of {dtype} "
                                f"({claimed} bytes), but the file holds {held}: truncated or forged")
                tables[name] = (tuple(shape), dtype)
    except error:
        raise
    except Exception as exc:  # not a zip, a broken member, a header numpy cannot parse
        raise error(f"{path}: not a readable .npz {what} file ({exc.__class__.__name__})") from None
    return tables


def controller_kind(meta: dict) -> str:
    """``"tabular"`` or ``"local"``: what a checked record (:func:`read_policy`) holds."""
    return meta.get("controller", "tabular")


@contextlib.contextmanager
def record_errors(path):
    """Turn a missing field or a table of the wrong form, met while building a controller from a record,
    into a :class:`PolicyFileError` naming the file and the field."""
    try:
        yield
    except PolicyFileError:
        raise
    except KeyError as exc:
        raise PolicyFileError(f"{path}: the policy record has no field {str(exc.args[0])[:60]!r}") from None
    except (TypeError, ValueError, AttributeError, OverflowError, IndexError) as exc:
        raise PolicyFileError(f"{path}: tables or record do not fit the recorded sizes and types ({exc})") from None


def reject_non_finite(path, data: dict) -> None:
    """Refuse tables holding NaN or inf, naming the first such table."""
    bad = {k: int(np.size(v) - np.isfinite(v).sum()) for k, v in data.items()
           if np.asarray(v).dtype.kind == "f" and not np.isfinite(v).all()}
    if bad:
        k, n = next(iter(bad.items()))
        raise PolicyFileError(f"{path}: table {k} holds {n} non-finite value(s) (nan or inf): not a usable policy")
