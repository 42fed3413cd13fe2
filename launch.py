#!/usr/bin/env python3
"""smp-flightsim command line: argument parsing only; the work is in `smp_flightsim.commands`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _parser() -> argparse.ArgumentParser:
    from aircraft.maneuver import builtin_maneuvers
    from smp_flightsim import __version__
    from smp_flightsim.commands.simulate import SimulateArgs
    from smp_flightsim.control.registry import FACTORIES
    from smp_flightsim.model.uncertainty import PRESETS
    from smp_flightsim.paper.scenario import builtin_scenario_names

    p = argparse.ArgumentParser(prog="smp-flightsim", description="Motion cueing and tracking control for a spherical motion platform.")
    p.add_argument("--version", action="version", version=f"smp-flightsim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    d = SimulateArgs()
    s = sub.add_parser("simulate", help="fly one of the paper's scenarios (or a scenario file) on the simulated plant and log it")
    s.add_argument("--scenario", default=d.scenario, metavar="NAME|FILE", help=f"{', '.join(builtin_scenario_names())} or a .toml file (default {d.scenario})")
    s.add_argument("--controller", choices=sorted(FACTORIES), default=d.controller)
    s.add_argument("--uncertainty", choices=sorted(PRESETS), default=None, help="uncertainty preset (default: the scenario's, rig)")
    s.add_argument("--duration", type=float, default=None, metavar="S", help="simulated seconds (default: the scenario's)")
    s.add_argument("--seed", type=int, default=d.seed)
    s.add_argument("--plant-rate", type=float, default=d.plant_rate_hz, metavar="HZ")
    s.add_argument("--control-rate", type=float, default=d.control_rate_hz, metavar="HZ")
    s.add_argument("--log", type=Path, default=None, metavar="PATH", help="run log CSV (default runs/<scenario>-<controller>-<time>.csv)")

    sub.add_parser("workspace", help="print the reachable workspace computed from the kinematics beside Table II")
    sub.add_parser("maneuvers", help="list the built-in maneuvers: name, aircraft, start, duration, what it flies")

    f = sub.add_parser("fly", help="fly a JSBSim maneuver through the washout and a controller on the simulated plant (the main job)")
    f.add_argument("--maneuver", default="phugoid", metavar="NAME|FILE",
                   help=f"{', '.join(builtin_maneuvers())} (`launch.py maneuvers` describes them) or a maneuver .toml (default phugoid)")  # fmt: skip
    f.add_argument("--aircraft", default=None, metavar="NAME", help="any aircraft shipped with JSBSim (default: the maneuver's, c172x)")
    f.add_argument("--altitude", type=float, default=None, metavar="FT", help="initial altitude, ft (default: the maneuver's)")
    f.add_argument("--airspeed", type=float, default=None, metavar="KT", help="initial calibrated airspeed, kt (default: the maneuver's)")
    f.add_argument("--controller", choices=sorted(FACTORIES), default="dob-smc")
    f.add_argument("--plant", choices=("sim", "hardware"), default="sim", help="sim: the simulated plant; hardware: the rig over UDP (docs/hardware-protocol.md)")
    f.add_argument("--hardware", default=None, metavar="HOST:PORT", help="the rig's address, with --plant hardware (e.g. an emulate-hardware on 127.0.0.1:9870)")
    f.add_argument("--key-file", type=Path, default=None, metavar="PATH", help="the rig's secret key (made by `launch.py key-file`): the link is authenticated (protocol version 3)")
    f.add_argument("--insecure-no-key", action="store_true", help="with --plant hardware: fly over the unauthenticated link (any process that can reach it could command the rig)")
    f.add_argument("--uncertainty", choices=sorted(PRESETS), default="rig")
    f.add_argument("--duration", type=float, default=None, metavar="S", help="flight seconds (default: the maneuver's)")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--log", type=Path, default=None, metavar="PATH", help="run log CSV (default runs/<maneuver>-<aircraft>-<controller>-<time>.csv)")
    f.add_argument("--washout", type=Path, default=None, metavar="FILE", help="TOML overriding washout parameters (scale, omega_n_rad_s, zeta, omega_b_rad_s, heading_offset)")
    f.add_argument("--washout-scale", default=None, metavar="SX,SY,SZ", help="translational scale per axis")
    view = f.add_mutually_exclusive_group()
    view.add_argument("--view", action="store_true", help="watch the run live in the browser, then replay it there (Ctrl-C to stop)")
    view.add_argument("--no-view", action="store_true", help="no viewer (the default)")
    f.add_argument("--host", default="127.0.0.1", help="viewer address (default 127.0.0.1; anything else is reachable by others)")
    f.add_argument("--port", type=int, default=8080, help="viewer port (default 8080; the next free one if busy)")
    f.add_argument("--no-pace", action="store_true", help="with --view: do not slow the run to real time")

    lv = sub.add_parser(
        "live",
        help="follow a running simulator's net-FDM telemetry (JSBSim, FlightGear) in real time, or fly JSBSim here from the browser (--pilot)",
        description="Listens on UDP for FlightGear net-FDM packets (version 24, 408 bytes; JSBSim: <output type=\"FLIGHTGEAR\" protocol=\"UDP\" "
        "port=\"PORT\" rate=\"60\"/>) at 20 to 240 Hz; washout and rotation stage on the stream, the controller at 50 Hz on the simulated "
        "plant paced to the wall clock or on the rig. Bad packets are dropped and counted; when telemetry stops the platform holds, then parks; it "
        "resumes with a ramp. Ctrl-C or SIGTERM parks the platform and closes the log as complete.",
    )
    lv.add_argument("--listen", default="127.0.0.1:5500", metavar="HOST:PORT", help="UDP address to listen on (default 127.0.0.1:5500; port 0: any free one, printed)")
    lv.add_argument("--controller", choices=sorted(FACTORIES), default="dob-smc")
    lv.add_argument("--plant", choices=("sim", "hardware"), default="sim", help="sim: the simulated plant paced to the wall clock; hardware: the rig over UDP")
    lv.add_argument("--hardware", default=None, metavar="HOST:PORT", help="the rig's address, with --plant hardware")
    lv.add_argument("--key-file", type=Path, default=None, metavar="PATH", help="the rig's secret key (made by `launch.py key-file`): the link is authenticated (protocol version 3)")
    lv.add_argument("--insecure-no-key", action="store_true", help="with --plant hardware: the unauthenticated link")
    lv.add_argument("--uncertainty", choices=sorted(PRESETS), default="rig", help="the simulated plant's uncertainty (default rig)")
    lv.add_argument("--seed", type=int, default=0)
    lv.add_argument("--log", type=Path, default=None, metavar="PATH", help="run log CSV (default runs/live-<controller>-<time>.csv)")
    lv.add_argument("--duration", type=float, default=None, metavar="S", help="park and end after S seconds (default: until Ctrl-C)")
    lview = lv.add_mutually_exclusive_group()
    lview.add_argument("--view", action="store_true", help="watch the platform live in the browser")
    lview.add_argument("--no-view", action="store_true", help="no viewer (the default, as for fly)")
    lv.add_argument("--pilot", action="store_true", help="run JSBSim here in real time, flown from the viewer's Pilot controls (opens the viewer)")
    lv.add_argument("--aircraft", default="c172x", metavar="NAME", help="with --pilot: any aircraft shipped with JSBSim (default c172x)")
    lv.add_argument("--host", default="127.0.0.1", help="viewer address (default 127.0.0.1)")
    lv.add_argument("--port", type=int, default=8080, help="viewer port (default 8080; the next free one if busy)")
    lv.add_argument("--runs", type=Path, default=Path("runs"), metavar="DIR", help="the viewer's runs folder and where logs go by default (default runs/)")

    e = sub.add_parser(
        "emulate-hardware",
        help="the simulated rig behind the UDP hardware protocol, in real time (for fly --plant hardware)",
        description="Steps the simulated plant in real time behind docs/hardware-protocol.md: velocity-controlled drives, "
        "a 100 ms command watchdog, feedback at 250 Hz to the first host that sends a valid command, and fault injection.",
    )
    e.add_argument("--port", type=int, required=True, help="UDP port to listen on (0: any free port, printed)")
    e.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    e.add_argument("--uncertainty", choices=sorted(PRESETS), default="rig")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--feedback-rate", type=float, default=250.0, metavar="HZ", help="feedback packets per second (default 250; must divide the 1 kHz plant rate)")
    e.add_argument("--drop", type=float, default=0.0, metavar="FRAC", help="fraction of datagrams lost, each direction")
    e.add_argument("--delay-ms", type=float, default=0.0, metavar="MS", help="added latency, each direction")
    e.add_argument("--jitter-ms", type=float, default=0.0, metavar="MS", help="extra latency, uniform in [0, MS]")
    e.add_argument("--corrupt", type=float, default=0.0, metavar="FRAC", help="fraction of datagrams with one bit flipped")
    e.add_argument("--die-after", type=float, default=None, metavar="S", help="stop dead after S seconds (a crashed target)")
    e.add_argument("--protocol", type=int, choices=(1, 2), default=2, help="with --insecure-no-key: the protocol version to speak (default 2; 1: an old rig whose AHRS reports Euler angles)")
    e.add_argument("--key-file", type=Path, default=None, metavar="PATH", help="the rig's secret key: only an outer loop holding it can enable or move the rig (protocol version 3)")
    e.add_argument("--insecure-no-key", action="store_true", help="serve the unauthenticated protocol (versions 2 or 1): whoever sends a valid command first takes the rig")

    kf = sub.add_parser("key-file", help="make a new rig key file (owner-only permissions) for emulate-hardware and fly / live --plant hardware --key-file")
    kf.add_argument("path", type=Path, metavar="PATH", help="the key file to create (never overwritten)")

    v = sub.add_parser("view", help="the browser viewer: 3D cockpit, playback, plots, logs, and flying from the browser")
    v.add_argument("log", type=Path, nargs="?", default=None, metavar="LOG", help="a run log to open")
    v.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    v.add_argument("--port", type=int, default=8080, help="port (default 8080; viser takes the next free one if busy)")
    v.add_argument("--runs", type=Path, default=Path("runs"), metavar="DIR", help="runs folder (default runs/)")

    rp = sub.add_parser(
        "replay",
        help="recompute a run log's metrics (--refly: fly its reference again), or fly a JSBSim / simple flight CSV",
        description="PATH is a run log (CSV with its JSON sidecar), a JSBSim CSV (<output type=\"CSV\">; its Q(1..4)_{LOCAL} quaternion "
        "when present, else Phi, Theta, Psi) or a simple flight CSV (time_s and qw, qx, qy, qz or roll_deg, pitch_deg, yaw_deg; optional "
        "p_deg_s q_deg_s r_deg_s, fx_m_s2 fy_m_s2 fz_m_s2 or north_m east_m down_m). Flights through the vertical and inverted replay.",
    )
    rp.add_argument("path", type=Path, metavar="PATH")
    rp.add_argument("--controller", choices=sorted(FACTORIES), default=None, help="controller for a flight log or --refly")
    rp.add_argument("--refly", action="store_true", help="fly a run log's reference again and print both side by side")
    rp.add_argument("--uncertainty", choices=sorted(PRESETS), default=None, help="plant uncertainty (default: the log's, or rig)")
    rp.add_argument("--format", dest="fmt", choices=("runlog", "jsbsim-csv", "flight-csv"), default=None, help="override the detected format")
    rp.add_argument("--seed", type=int, default=0)
    rp.add_argument("--log", type=Path, default=None, metavar="OUT", help="run log to write (default under runs/)")
    rp.add_argument("--view", action="store_true", help="then play it (or the re-flown / replayed run) in the browser viewer at 127.0.0.1:8080")

    rn = sub.add_parser("runs", help="list the runs folder: name, maneuver, aircraft, controller, e_Max, status")
    rn.add_argument("folder", type=Path, nargs="?", default=Path("runs"), metavar="DIR")

    pp = sub.add_parser(
        "paper",
        help="run the paper's experiments with every controller: Tables IV-V, robustness, effort, lag, T1, figures",
        description="Runs every scenario of the paper on the simulated plant under the rig preset with both families of controllers: "
        "on SO(3) (pid, i-smc, i-smc-encoder, dob-smc) and the paper's forms on ZYX Euler angles (pid-euler, i-smc-euler, "
        "i-smc-encoder-euler, dob-smc-euler, dob-smc-printed). JSON shape: {table_iv: {step|sine: {ctrl: {roll|pitch|yaw: {rmse_deg, emax_deg}}}}, "
        "table_v: {position: {ctrl: {x|y|z: {rmse_m, emax_m}}}, coupled_rotation: {...}}, robustness: {scenario: {ctrl: {roll: ...}}}, "
        "effort, lag_s, convergence_s, limit_steps, t1, ordering: {so3|euler: {scenario: {axis: {rmse, emax}}}}, "
        "and with --seeds N: seeds: {n, rows: {scenario: {ctrl: {axis: {rmse_median, rmse_worst, emax_median, emax_worst}}}}, ordering}}.",
    )
    pp.add_argument("--out", type=Path, default=Path("runs/paper"), metavar="DIR", help="figures and logs (default runs/paper)")
    pp.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the results as JSON")
    pp.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    pp.add_argument("--scenarios", default=None, metavar="A,B",
                    help="only these scenarios or flights (comma-separated; default all, with the flights phugoid, dutch-roll, loop)")
    pp.add_argument("--seeds", type=int, default=1, metavar="N",
                    help="also fly seeds 1..N-1 and report RMSE and e_Max as the median and the worst of the N seeds (default 1)")

    t = sub.add_parser(
        "tune",
        help="run again the procedure that chose the default DOB-SMC's gains: a grid over the training scenarios (about 4 min)",
        description="Flies every point of control.tuning.GRID on the training scenarios (smp_flightsim/paper/scenarios/training) with the "
        "training seeds, ranks them by the documented cost (errors and torque chatter; out if a limit acts while a run is judged) and says whether "
        "the shipped default (gains.DOB_SMC_TUNED) is the winner.",
    )
    t.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    t.add_argument("--top", type=int, default=10, metavar="N", help="show the best N (default 10)")
    t.add_argument("--seeds", type=int, default=5, metavar="N", help="use the first N training seeds (default all 5)")

    c = sub.add_parser(
        "campaign",
        help="a Monte Carlo campaign: maneuvers and scenarios x controllers x samples of the rig's uncertainty (local pool or Dask)",
        description="Flies every case x controller x sample of a campaign file (docs/campaign-format.md; examples in campaigns/) and writes "
        "samples.csv, summary.json, report.txt and a PNG per case in --out. With --sample, --case and --controller it flies that one sample "
        "again and writes its run log.",
    )
    c.add_argument("file", type=Path, metavar="FILE.toml", help="the campaign file")
    c.add_argument("--out", type=Path, default=None, metavar="DIR", help="results folder (default runs/campaign-<name>-<time>)")
    c.add_argument("--dask", default=None, metavar="ADDRESS", help="run on this dask.distributed scheduler (e.g. tcp://127.0.0.1:8786)")
    c.add_argument("--jobs", type=int, default=None, metavar="N", help="local processes (default: every core)")
    c.add_argument("--sample", type=int, default=None, metavar="I", help="fly sample I again (with --case and --controller) and log it")
    c.add_argument("--case", default=None, metavar="NAME", help="with --sample: the maneuver or scenario")
    c.add_argument("--controller", default=None, metavar="C", help="with --sample: the controller")
    c.add_argument("--log", type=Path, default=None, metavar="PATH", help="with --sample: the run log (default runs/campaign-<name>-<case>-<controller>-sample<I>-<time>.csv)")
    c.add_argument("--digest", default=None, metavar="D", help="with --sample: refuse unless the campaign file is the one that ran (the summary's commands give it)")

    rq = sub.add_parser(
        "report",
        help="what the pilot perceives in the aircraft and on the platform over a run log: an HTML page, its figures' JSON and PNGs",
        description="From a flight's run log: the aircraft's and the platform's body rates and specific force at the pilot's head, both "
        "through the vestibular models (cueing.perception); per channel the perceived error, false cues and the motion delay against "
        "FAA Part 60's 150 ms. Writes report.html (opens without a server), report.json and a PNG per figure in --out.",
    )
    rq.add_argument("log", type=Path, metavar="LOG", help="a run log (CSV with its JSON sidecar) of a flight (fly, replay, live)")
    rq.add_argument("--out", type=Path, default=None, metavar="DIR", help="folder to write (default: LOG's name with .report, beside it)")
    rq.add_argument("--head", default=None, metavar="X,Y,Z", help="where the platform's motion is taken: the pilot's head from the cockpit centre, m, "
                    "cockpit axes forward-left-up (default 0,0,0; a negative first value as --head=-0.1,0,0.3); the aircraft's is at its pilot")

    om = sub.add_parser(
        "omct",
        help="the objective motion cueing test: frequency response of washout, rotation stage, controller and plant (Bode PNGs, JSON)",
        description="Drives the whole motion system with one sine at a time at the 12 frequencies 10^(k/5) rad/s, k = -5..6 "
        "(ICAO Doc 9625's OMCT): roll, pitch and yaw rate in -> platform rate; surge, sway and heave specific force in -> platform "
        "specific force at the pilot; the cross-couplings pitch->surge, roll->sway, surge->pitch, sway->roll. Amplitudes within 10 % of the "
        "tightest translational limit and 25 % of the rotation stage's allowance while measured, and each input again at a quarter of "
        "that (the amplitude dependence, flagged beyond 2 %); prints the gain/phase tables and writes omct.json and Bode PNGs in --out. "
        "Exit 1 when a run had a limit flag, a cue gap, or used a translational limit beyond 20 % while measured.",
    )
    om.add_argument("--controller", choices=sorted(FACTORIES), default="dob-smc")
    om.add_argument("--uncertainty", choices=sorted(PRESETS), default="rig")
    om.add_argument("--seed", type=int, default=0)
    om.add_argument("--out", type=Path, default=None, metavar="DIR", help="results folder (default runs/omct-<controller>-<UTC time>)")
    om.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the JSON to FILE")
    om.add_argument("--jobs", type=int, default=2, help="processes (default 2)")

    r = sub.add_parser(
        "regress",
        help="e_Max of the regression suite against the committed baseline (exit 0 ok, 1 regressed, 2 bad input)",
    )
    r.add_argument("--baseline", type=Path, default=None, metavar="FILE", help="baseline JSON (default: the committed one)")
    r.add_argument("--update-baseline", action="store_true", help="rewrite the baseline with the values measured now")
    r.add_argument("--tolerance", type=float, default=0.10, metavar="FRAC", help="allowed relative increase (default 0.10)")
    r.add_argument("--scenarios", default=None, metavar="A,B", help="only these scenarios or flights (comma-separated; flights: phugoid, dutch-roll, loop)")
    r.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    return p


def main(argv: list[str] | None = None) -> int:
    from smp_flightsim.commands.errors import UserError, report
    from smp_flightsim.paper.scenario import ScenarioError

    args = _parser().parse_args(argv)
    try:
        if args.command == "simulate":
            from smp_flightsim.commands import simulate

            return simulate.run(
                simulate.SimulateArgs(
                    scenario=args.scenario,
                    controller=args.controller,
                    uncertainty=args.uncertainty,
                    duration_s=args.duration,
                    seed=args.seed,
                    plant_rate_hz=args.plant_rate,
                    control_rate_hz=args.control_rate,
                    log=args.log,
                )
            )
        if args.command == "fly":
            from smp_flightsim.commands import fly

            scale = None
            if args.washout_scale is not None:
                try:
                    scale = tuple(float(v) for v in args.washout_scale.split(","))
                except ValueError:
                    raise UserError(f"--washout-scale must be three numbers SX,SY,SZ, got {args.washout_scale!r}") from None
                if len(scale) != 3:
                    raise UserError(f"--washout-scale must be three numbers SX,SY,SZ, got {args.washout_scale!r}")
            return fly.run(
                fly.FlyArgs(
                    maneuver=args.maneuver,
                    aircraft=args.aircraft,
                    altitude_ft=args.altitude,
                    airspeed_kcas=args.airspeed,
                    controller=args.controller,
                    plant=args.plant,
                    hardware=args.hardware,
                    key_file=args.key_file,
                    insecure_no_key=args.insecure_no_key,
                    uncertainty=args.uncertainty,
                    duration_s=args.duration,
                    seed=args.seed,
                    log=args.log,
                    view=args.view,
                    host=args.host,
                    port=args.port,
                    pace=not args.no_pace,
                    washout_file=args.washout,
                    washout_scale=scale,  # type: ignore[arg-type]
                )
            )
        if args.command == "live":
            from smp_flightsim.commands import live

            return live.run(
                live.LiveArgs(listen=args.listen, controller=args.controller, uncertainty=args.uncertainty, seed=args.seed, log=args.log,
                              duration_s=args.duration, view=args.view, host=args.host, port=args.port, pilot=args.pilot,
                              aircraft=args.aircraft, plant=args.plant, hardware=args.hardware, key_file=args.key_file,
                              insecure_no_key=args.insecure_no_key, runs_dir=args.runs)  # fmt: skip
            )
        if args.command == "emulate-hardware":
            from smp_flightsim.commands import emulate

            return emulate.run(
                emulate.EmulateArgs(
                    args.port, args.host, args.uncertainty, args.seed, args.feedback_rate,
                    args.drop, args.delay_ms, args.jitter_ms, args.corrupt, args.die_after, args.protocol, args.key_file, args.insecure_no_key,
                )  # fmt: skip
            )
        if args.command == "key-file":
            from smp_flightsim.commands import keyfile

            return keyfile.run(args.path)
        if args.command == "replay":
            from smp_flightsim.commands import replay

            return replay.run(
                replay.ReplayArgs(args.path, args.controller, args.refly, args.view, args.log, args.fmt, args.uncertainty, args.seed)
            )
        if args.command == "view":
            from smp_flightsim.commands import view

            return view.run(args.log, args.host, args.port, args.runs)
        if args.command == "runs":
            from smp_flightsim.commands import runs

            return runs.run(args.folder)
        if args.command == "paper":
            from smp_flightsim.commands import paper

            names = [n for n in args.scenarios.split(",") if n] if args.scenarios else None
            return paper.run(args.out, args.json, args.jobs, names, args.seeds)
        if args.command == "tune":
            from smp_flightsim.commands import tune

            return tune.run(args.jobs, args.top, args.seeds)
        if args.command == "campaign":
            from smp_flightsim.commands import campaign

            return campaign.run(campaign.CampaignArgs(args.file, args.out, args.dask, args.jobs, args.sample, args.case, args.controller, args.log,
                                                      args.digest))  # fmt: skip
        if args.command == "report":
            from smp_flightsim.commands import report as report_command

            return report_command.run(args.log, args.out, args.head)
        if args.command == "omct":
            from smp_flightsim.commands import omct

            return omct.run(omct.OmctArgs(controller=args.controller, uncertainty=args.uncertainty, seed=args.seed, out=args.out,
                                          json_path=args.json, jobs=args.jobs))
        if args.command == "regress":
            from smp_flightsim.commands import regress

            names = [n for n in args.scenarios.split(",") if n] if args.scenarios else None
            return regress.run(args.baseline, args.update_baseline, args.tolerance, names, jobs=args.jobs)
        if args.command == "workspace":
            from smp_flightsim.commands import workspace

            return workspace.run()
        if args.command == "maneuvers":
            from smp_flightsim.commands import maneuvers

            return maneuvers.run()
    except (UserError, ScenarioError) as exc:
        return report(exc)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    raise AssertionError(args.command)


if __name__ == "__main__":
    sys.exit(main())
