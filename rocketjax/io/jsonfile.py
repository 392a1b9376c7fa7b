"""JSON documents: results as strict JSON (NaN and infinities as null, arrays as lists)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

__all__ = ["to_jsonable", "dumps", "write_json", "atomic_write_text", "temporary_path",
           "remove_stale_temporaries"]


def to_jsonable(x):
    """``x`` with NumPy and JAX values made plain Python: arrays become lists, non-finite floats
    None."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.bool_):
        return bool(x)
    if hasattr(x, "shape") and hasattr(x, "tolist"):  # jax arrays
        return to_jsonable(np.asarray(x))
    return x


def dumps(doc) -> str:
    """JSON text of a result document (NaN/inf become null, arrays become lists), indent 2."""
    return json.dumps(to_jsonable(doc), indent=2, allow_nan=False)


def temporary_path(path) -> Path:
    """The temporary file beside ``path`` that an atomic write goes through:
    ``.NAME.tmpPID`` (the writing process's id)."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process: leave its file alone
        return True
    return True


def remove_stale_temporaries(folder, patterns=("*",)) -> list[Path]:
    """Remove the temporary files (``.NAME.tmpPID``, :func:`temporary_path`) that killed
    processes left in ``folder`` for names matching ``patterns``; files of a process still
    running are kept. Returns the paths removed."""
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    for pattern in patterns:
        for p in folder.glob(f".{pattern}.tmp*"):
            pid = p.name.rsplit(".tmp", 1)[-1]
            if pid.isdigit() and _alive(int(pid)):
                continue
            try:
                p.unlink()
                removed.append(p)
            except OSError:
                pass
    return removed


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path`` and move it into place."""
    path = Path(path)
    tmp = temporary_path(path)
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def write_json(path, doc) -> None:
    """``dumps(doc)`` and a newline, written atomically to ``path``."""
    atomic_write_text(path, dumps(doc) + "\n")
