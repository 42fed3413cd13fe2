"""Files in and out: a TOML input read with one-line errors that name it, and files written whole or
not at all (the run log's sidecar, the campaign's and the report's results)."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any


def read_toml(path: Path, error: type[ValueError]) -> dict[str, Any]:
    """The parsed file; `error` naming the file (and the line, for a syntax error) when it cannot be read."""
    try:
        return tomllib.loads(path.read_text())
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: {exc}") from None


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write `data` to `path` through a temporary file beside it replaced in one step, so a reader
    (or a second Ctrl-C) never sees half a file."""
    tmp = path.with_name(path.name + ".tmp")
    if isinstance(data, bytes):
        tmp.write_bytes(data)
    else:
        tmp.write_text(data)
    os.replace(tmp, path)
