"""The model file format: a versioned .npz of named arrays with JSON metadata and a checksum,
written atomically and read without pickle (what BodyModel.save and load put in and take out).

The metadata (``__meta__``, JSON) holds the format name and version, the steps, seed, arm and
learning parameters, and a SHA-256 over the metadata and every array's name, dtype, shape and
bytes; the arrays are the model's learned state under names such as ``posture/nodes``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
import zlib
from pathlib import Path

import numpy as np

from .errors import FileExists, SurereachError

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "READS_VERSIONS", "checksum", "write", "read"]

FORMAT_NAME = "surereach-body-model"
FORMAT_VERSION = 3
READS_VERSIONS = (1, 2, 3)
"""Format versions `read` accepts: version 1 files (surereach 0.1 and 0.2) have no forward model; they
load with an empty one, which further learning fills. Versions 1 and 2 store each mapping as
fixed-width slots (max_weights per posture node), version 3 as compressed sparse rows."""


def checksum(arrays: dict[str, np.ndarray], meta: dict) -> str:
    """SHA-256 over the metadata (but its checksum) and every array's name, dtype, shape, bytes."""
    h = hashlib.sha256()
    h.update(json.dumps({k: v for k, v in meta.items() if k != "checksum"}, sort_keys=True).encode())
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write(path, arrays: dict[str, np.ndarray], meta: dict, overwrite: bool = True) -> Path:
    """Write arrays and metadata (its checksum added) to `path` (".npz" appended if missing),
    atomically: temporary file, fsync, rename, readable by the user as their umask allows.
    overwrite=False: raise FileExists rather than replace an existing file (checked
    atomically, when the file is put in place)."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    meta = {**meta, "checksum": checksum(arrays, meta)}
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise SurereachError(f"cannot write {path}: directory {directory} does not exist")
    if path.is_dir():
        raise SurereachError(f"cannot write {path}: it is a directory; give a file name such as model.npz")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise SurereachError(f"cannot write {path}: {exc.strerror}") from exc
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)        # mkstemp makes it 0600
        with os.fdopen(fd, "wb") as f:
            np.savez(f, __meta__=np.array(json.dumps(meta)), **arrays)
            f.flush()
            os.fsync(f.fileno())
        if overwrite:
            os.replace(tmp, path)
        else:
            _publish_new(tmp, path)
    except FileExistsError:
        os.unlink(tmp)
        raise FileExists(f"cannot write {path}: the file exists (overwrite=True replaces it)") from None
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise SurereachError(f"cannot write {path}: {exc.strerror or exc}") from exc
        raise
    return path


def read(path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and metadata of a model file, after checking that it is one (never
    unpickling anything), of a version this surereach reads, with a matching checksum."""
    path = Path(path)
    if not path.is_file():
        raise SurereachError(f"model file {path} does not exist")
    unreadable = f"{path} is not a readable surereach model file"
    damaged = (OSError, ValueError, EOFError, KeyError, NotImplementedError, zipfile.BadZipFile, zlib.error)
    try:
        with open(path, "rb") as f:
            head = f.read(6)
    except OSError as exc:
        raise SurereachError(f"{unreadable} ({exc.strerror})") from exc
    if not head.startswith(b"PK") and head != b"\x93NUMPY":
        # anything else NumPy would take for pickled data and advise loading unsafely: never
        raise SurereachError(f"{unreadable}: a model is a .npz archive written by `surereach learn` or "
                             "BodyModel.save")
    try:
        z = np.load(path, allow_pickle=False)
    except damaged as exc:
        raise SurereachError(f"{unreadable} ({exc})") from exc
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise SurereachError(f"{unreadable}: it holds a single array, not a saved model (.npz)")
    try:
        with z:
            arrays = {k: z[k] for k in z.files}
    except damaged as exc:
        raise SurereachError(f"{unreadable}: it is damaged ({exc})") from exc
    meta_raw = arrays.pop("__meta__", None)
    try:
        meta = json.loads(str(meta_raw)) if meta_raw is not None else None
    except ValueError:
        meta = None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise SurereachError(f"{path} is not a surereach model file (no model metadata)")
    if meta.get("version") not in READS_VERSIONS:
        raise SurereachError(f"{path} has model format version {meta.get('version')!r}; this surereach "
                             f"reads versions {', '.join(map(str, READS_VERSIONS))}: relearn the model with this version")
    if checksum(arrays, meta) != meta.get("checksum"):
        raise SurereachError(f"{path} is corrupted: its checksum does not match its contents")
    return arrays, meta


def _publish_new(tmp: str, path: Path) -> None:
    """Move `tmp` to `path` unless `path` exists (FileExistsError): a hard link fails if the
    file exists however late it appeared; where there are no hard links, check, then rename."""
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise
    except OSError:
        if path.exists():
            raise FileExistsError(path) from None
        os.replace(tmp, path)
    else:
        os.unlink(tmp)
