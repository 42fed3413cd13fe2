"""The Objective Motion Cueing Test (OMCT): the frequency response of the whole motion system.

The test (ICAO Doc 9625, Manual of Criteria for the Qualification of Flight Simulation Training
Devices, Vol. I; designed and evaluated by R. Hosman and S. Advani, "Design and evaluation of the
objective motion cueing test and criterion", The Aeronautical Journal, 2016): one sine at a time
into the motion cueing's input, at the 12 frequencies 10^(k/5) rad/s, k = -5..6 (0.100 to 15.85
rad/s), and the motion measured at the pilot; gain and phase per frequency. Here the whole chain
is the product's: a synthetic aircraft motion (`aircraft.trajectory.FlightTrajectory`) through the
washout and the rotation feasibility stage (`flight.reference_from_trajectory`), the controller
and the simulated plant (`loop.simulate`), the motion at the pilot's head from the log
(`fidelity.motion.head_motion`, the head at the cockpit centre).

The package, by concern (each name is imported from the module that defines it):
- `design`: what is flown: `OmctConfig`, the timing (`Plan`, `plan`), the rotation allowance and
  the inputs' amplitudes, the aircraft's motion for one input, the runs (`Case`, `cases`);
- `measure`: flying and measuring: the Fourier coefficients and noise bins, one run (`measure`),
  the responses and their amplitude dependence (`Response`, `OmctResult`, `assemble`), the checks
  (`check`) and the whole test (`run_omct`);
- `output`: what is written and printed: `to_json`, `render_tables`, `write_bode`.

Axes and units: inputs and outputs in the cockpit's body axes, forward-left-up (the aircraft's
forward-right-down turned by `cueing.washout.aircraft_to_platform_axes`), so that one-to-one
rotation is gain 1, phase 0. Rates rad/s, specific force m/s^2 (gravity included), phase in
degrees only in `*_deg` names.
- Rotational inputs ("roll", "pitch", "yaw"): the aircraft turns about that body axis about the
  pilot, angle Theta sin(w t) (rate Theta w cos(w t), the input), no translation (specific force
  R^T (-g) in the aircraft's axes); the run starts on that motion.
- Translational inputs ("surge", "sway", "heave"): the aircraft stays level, inertial acceleration
  A sin(w t) along that axis; the input is its specific force at the pilot.
- Responses: "roll", "pitch", "yaw" (rate in -> platform rate out), "surge", "sway", "heave"
  (specific force in -> platform specific force at the head out), and the cross-couplings
  "pitch->surge", "roll->sway" (rate in -> specific force out, (m/s^2)/(rad/s): tilting presents
  gravity, as the aircraft's own pitch does) and "surge->pitch", "sway->roll" (specific force in ->
  rate out, (rad/s)/(m/s^2): ~0 on the SMP, which has no tilt coordination).

Amplitudes (`input_amplitude`): per frequency, a stated share of what the chain allows, off every
limit: translation `limit_share` (10 %) of the tightest of the washout's input clip
(`Washout.input_limit`, where tanh(x) departs from x by 0.3 %) and the position box, velocity and
acceleration limits (`closedloop.platform.platform_limits`), judged on the designed filter's steady state;
rotation `rotation_share` (25 %) of what the rotation stage may use of the wheels' rate and
acceleration about that axis at neutral (`model.capability`, `FeasibilityParams` margins), and at
most `max_angle_rad` (3 deg, where gravity's sin(theta) departs from theta by 0.05 %). The bound
holds in the measurement window (the steady state; measured there the binding limit's peak is
within 0.5 % of its share); the start transient, in the settle, is not bounded by it: heave at
3.98 rad/s reaches 13.5 % of the position limit (the JSON's `checks` give both peaks). Every
run is checked (`check`): no limit flag on any control step, no cue gap, no translational limit
beyond `LINEAR_SHARE_WARN` (20 %) in the measurement window; the command exits 1 otherwise.

Amplitude dependence: the controlled platform is not linear (the DOB-SMC's k1 <sigma>^p and
rho_D sgn(sigma) terms; the rig preset's Coulomb friction, 1.5 N m per rotational axis), so every
input is flown again at `small_fraction` (a quarter) of its amplitude and each point reports
|H / H_small - 1| with its noise estimate (`Response.dependence`). A point is flagged (`!`) when
its gain is resolved at both amplitudes and the dependence exceeds `AMPLITUDE_BOUND` (2 %) by more
than three noise estimates; `*` when the noise leaves its side of the bound open. A flagged point
is the platform's property, not a failure of the test: a warning, exit status 0. Measured
(dob-smc, rig, seed 0): flagged at 10 rad/s roll, pitch, yaw 3.2..3.6 %, surge, sway, heave
5.5..7.1 %, at 15.85 rad/s roll, pitch, yaw 6.3..6.5 %, surge, sway, heave 9.0..10.5 %, and the
rotational cross-couplings with their rotations; at or below 6.31 rad/s the rotations within
0.7 %, heave within 0.9 %, surge and sway from 1.6 rad/s up 0.2..3.5 % (below it, in the noise,
2..24 %; the translational cross-couplings, noise, everywhere).
The amplitudes, decided by measurement at 15.85 rad/s: the rotation's gain falls with the
amplitude without levelling off (roll 1.078, 1.047, 1.017, 0.967, 0.907 at 25, 12.5, 6.25, 3.1,
1.6 % of the allowance: the controller's peak shrinks, then the friction takes over; with
uncertainty "none" it levels off at 1.04 below 6 %), so no smaller amplitude gives a small-signal
response, and the dependence over a quarter is least at 25 % (6.3 %; 8.8 % at 12.5 %, 12.6 % at
6.25 %): the rule keeps 25 %. Translation does level off at small amplitudes (at 15.85 rad/s
below 2.5 % of the limits, 1.10 of the design against 0.92..0.97 at 10 %, figures from before the washout's acceleration output became each step's mean, 0.96..0.97 at 10 % since; at 10 rad/s below
1.25 %, 0.95..0.96 and phase 0 against 0.93..0.95 and -5..-6 deg), but there the low frequencies
drown in the noise (at 2.5 % the surge's is 17 % and 31 % of the designed gain at 0.1 and 0.16
rad/s): the rule keeps 10 %, and the JSON's `small_amplitude_*` (2.5 %) is the small-signal
response at 15.85 rad/s.

Timing (`Plan`): the washout's slowest pole (0.25 rad/s by default) and the controller settle over
`settle_time_constants` (5) of the slowest time constant rounded up to whole periods; then the
measurement over whole periods, at least `min_periods` (10: 628 s at 0.1 rad/s) and
`min_measure_s` (40 s).

Measurement (`fourier_coefficient`): the complex amplitude at w of every input and output over
the measurement window, H = Y / U. The platform's own motion at w (sensor noise, random slip:
the attitude's tilt noise times g dominates the translational outputs at low frequency) is taken
out by a null run per frequency: the same seed, the aircraft still and level, the same window;
H = (Y - Y_null) / U, exact for a linear system whose noise does not depend on the input, and
`raw` keeps Y / U. `noise` estimates what is left: the difference signal's rms amplitude at the
six neighbouring whole-window frequencies w (M +/- 1, 2, 3) / M (no input there; within 30 % of w),
per unit input. The platform's acceleration in `head_motion` is the central difference of its
logged velocity, which scales a sine's by sinc(w dt) = sin(w dt) / (w dt) exactly (no phase); the
inertial part of the specific force's coefficient (all but R^T g e_z) is divided by it.

Reference curves: rotation 1:1; translation the washout's design H(s) = scale s^2 / (s^2 + 2 zeta
w_n s + w_n^2) * s / (s + w_b) (`WashoutParams.designed_response`), continuous; the cross-couplings the
aircraft's own (the same analysis on its specific force and rates). The washout runs discretised
by zero-order hold at the control step: its position and velocity outputs lag the continuous
design by half a step (w dt / 2: 0.6, 2.3, 5.7, 9.1 deg at 1, 3.98, 10, 15.85 rad/s and 50 Hz),
its acceleration output (the controller's feed-forward, from the state and the held input at the
sample) only 0.4 deg at 15.85 rad/s, with 5 % more gain. Measured against the continuous design
(dob-smc, rig, seed 0): -0.4..-0.9 deg at 1 rad/s, -2.5..-2.6 at 3.98, -4.2..-5.9 at 6.31 and 10
(the half step and up to 1 deg more), and only -1.7..-3.4 at 15.85: there the platform's phase is
nearer the acceleration output's than the position's.
"""
