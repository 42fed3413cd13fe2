"""The results folder a command makes when the user named none."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from smp_flightsim.commands.errors import UserError


def new_results_folder(runs_dir: Path, name: str) -> Path:
    """runs_dir/NAME-<UTC time>, or -2, -3 ... after it when that exists, created here (so no two
    runs share one); UserError when none can be created."""
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    for n in range(1000):
        folder = runs_dir / f"{name}-{stamp}{'' if n == 0 else f'-{n + 1}'}"
        try:
            folder.mkdir(parents=True)
            return folder
        except FileExistsError:
            continue
        except OSError as exc:
            raise UserError(f"cannot create the results folder {folder}: {exc.strerror or exc}") from None
    raise UserError(f"cannot find a free results folder name in {runs_dir}")
