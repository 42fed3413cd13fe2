"""`python -m bench.cueing_modes [--seeds N] [--jobs J] [--out DIR] [FLIGHT ...]`: the cueing modes
judged by what is perceived (issue 27's table).

Each flight (a built-in maneuver or a maneuver file) is flown with dob-smc on the rig preset in
every mode (`--cueing one-to-one | tilt | perceptual`) and each seed, each run judged by
`launch.py report`; the table gives per flight and mode the mean over the seeds (range in
brackets where it spans more than the last digit) of the perceived figures the issue judges: per
specific-force channel the perceived error RMS (m/s^2) and spurious seconds, the false (reversed)
heave and surge seconds, the vector RMS, the largest perceived angular-velocity error per axis
(deg/s) beside the canal thresholds (3.0 / 3.6 / 2.6), and the tracking: the platform's attitude
e_Max against the mode's reference (deg) and the limits that acted (the plant's flags, 0: none).
The runs' logs and reports stay in --out and are used again by a later call (not flown again)
while the software is the same (its source digest, kept in --out).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from smp_flightsim import SOURCE_DIGEST
from smp_flightsim.runlog import read_run_log

MODES = ("one-to-one", "tilt", "perceptual")
FLIGHTS = ("turn", "docs/examples/turn-737.toml", "phugoid", "dutch-roll", "loop")
ROOT = Path(__file__).resolve().parent.parent


def _one(flight: str, mode: str, seed: int, out: Path, cueing_file: Path | None, reuse: bool) -> dict:
    name = Path(flight).stem
    tag = f"{name}-{mode}{'-' + cueing_file.stem if cueing_file and mode != 'one-to-one' else ''}-{seed}"
    log = out / f"{tag}.csv"
    rep = out / f"{tag}.report"
    if not (reuse and (rep / "report.json").exists()):
        fly = [sys.executable, str(ROOT / "launch.py"), "fly", "--maneuver", flight, "--cueing", mode, "--seed", str(seed), "--log", str(log)]
        if cueing_file is not None and mode != "one-to-one":
            fly += ["--cueing-file", str(cueing_file)]
        subprocess.run(fly, check=True, capture_output=True, cwd=out)
        subprocess.run([sys.executable, str(ROOT / "launch.py"), "report", str(log), "--out", str(rep)], check=True, capture_output=True, cwd=out)
    doc = json.loads((rep / "report.json").read_text())
    meta = json.loads(log.with_suffix(".json").read_text())
    opt = (meta.get("summary") or {}).get("optimiser")
    ch = doc["channels"]
    flown = read_run_log(log)
    return {
        "flight": name, "mode": mode, "seed": seed,
        **{f"{c}_rms": ch[c]["perceived_error_rms"] for c in ("surge", "sway", "heave")},
        **{f"{c}_spurious_s": ch[c]["spurious_cue_s"] for c in ("surge", "sway", "heave")},
        **{f"{c}_false_s": ch[c]["false_cue_s"] for c in ("surge", "sway", "heave")},
        **{f"{c}_max_deg_s": ch[c]["perceived_error_max"] * 57.29577951308232 for c in ("roll", "pitch", "yaw")},
        **{f"{c}_spurious_s": ch[c]["spurious_cue_s"] for c in ("roll", "pitch", "yaw")},
        "vector_rms": doc["specific_force_error_rms_m_s2"],
        "att_emax_deg": float(flown.data["att_err_deg"].max()), "limits_acted": int(meta["summary"]["limit_flags_any"]),
        "solve_s": None if opt is None else opt["solve_s"], "converged": None if opt is None else opt["converged"],
    }  # fmt: skip


COLUMNS = (("sway_rms", "sway RMS"), ("sway_spurious_s", "sway spur s"), ("surge_rms", "surge RMS"), ("surge_spurious_s", "surge spur s"),
           ("heave_rms", "heave RMS"), ("vector_rms", "vector RMS"), ("heave_false_s", "heave rev s"), ("surge_false_s", "surge rev s"),
           ("roll_max_deg_s", "roll max"), ("pitch_max_deg_s", "pitch max"), ("yaw_max_deg_s", "yaw max"), ("att_emax_deg", "e_Max deg"),
           ("limits_acted", "limits"), ("solve_s", "solve s"))  # fmt: skip


def _cell(values: list[float | None]) -> str:
    v = [x for x in values if x is not None]
    if not v:
        return "-"
    mean, lo, hi = sum(v) / len(v), min(v), max(v)
    text = f"{mean:.3g}"
    return text if f"{lo:.2g}" == f"{hi:.2g}" else f"{text} [{lo:.2g}..{hi:.2g}]"


def table(rows: list[dict]) -> str:
    lines = ["| flight | mode | " + " | ".join(h for _, h in COLUMNS) + " |", "|" + "---|" * (len(COLUMNS) + 2)]
    for flight in dict.fromkeys(r["flight"] for r in rows):
        for mode in MODES:
            sel = [r for r in rows if r["flight"] == flight and r["mode"] == mode]
            if sel:
                lines.append(f"| {flight} | {mode} | " + " | ".join(_cell([r[k] for r in sel]) for k, _ in COLUMNS) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.cueing_modes", description=__doc__.split("\n\n")[0])
    p.add_argument("flights", nargs="*", default=list(FLIGHTS))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("runs/cueing-modes"))
    p.add_argument("--modes", default=",".join(MODES))
    p.add_argument("--cueing-file", type=Path, default=None, help="the tilting modes' parameters (fly --cueing-file)")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    marker = args.out / "source-digest"  # the software the runs in --out were flown with: others are flown again
    reuse = marker.exists() and marker.read_text().strip() == SOURCE_DIGEST
    marker.write_text(SOURCE_DIGEST + "\n")
    flights = [f if not f.endswith(".toml") else str(Path(f).resolve() if Path(f).exists() else ROOT / f) for f in args.flights]
    out = args.out.resolve()
    work = [(f, m, s) for f in flights for m in args.modes.split(",") for s in range(args.seeds)]
    with ThreadPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(lambda w: _one(w[0], w[1], w[2], out, args.cueing_file.resolve() if args.cueing_file else None, reuse), work))
    (args.out / "cueing-modes.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
