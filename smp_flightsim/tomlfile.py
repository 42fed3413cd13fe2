"""Reading a TOML input file with one-line errors that name it (scenario and campaign files)."""

from __future__ import annotations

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
