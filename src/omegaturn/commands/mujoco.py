"""``omegaturn mujoco GAIT.json``: run a gait file in the MuJoCo physics engine (optional extra)."""

from __future__ import annotations

ORDER = 40

import argparse
import contextlib
import json
import sys

from .._validate import InputError
from ._common import FIGURE_SUFFIXES, add_scheduler_arg, add_seed_arg, int_arg, output_path, real_arg, scheduler_from_args


def _floats(name, n=None):
    """argparse type: comma-separated numbers (exactly ``n`` when given); errors name the flag."""
    def conv(s):
        try:
            vals = tuple(float(x) for x in s.split(","))
        except ValueError:
            from .._validate import show
            raise argparse.ArgumentTypeError(f"{name}: expected comma-separated numbers, got {show(s)}") from None
        if n is not None and len(vals) != n:
            raise argparse.ArgumentTypeError(f"{name}: expected {n} comma-separated numbers, got {len(vals)}")
        return vals
    conv.__name__ = name
    return conv


def _require_sim():
    """One-line error (exit 2) when the optional MuJoCo extra is missing."""
    from .._validate import InputError
    try:
        import omegaturn.sim  # noqa: F401 (imports mujoco with Ctrl-C held back: its glfw probe starts a child)
    except ImportError:
        raise InputError("mujoco: not installed; install the optional extra with "
                         "`pip install omegaturn[sim]` (or `pip install mujoco`)") from None
    except Exception as e:  # e.g. MUJOCO_GL names an OpenGL backend that is not installed
        raise InputError(f"mujoco: cannot be imported ({type(e).__name__}: {e}); if MUJOCO_GL is set, "
                         "unset it or install the OpenGL library it names") from None


@contextlib.contextmanager
def progress_bar(desc: str, *, enabled: bool = True):
    """A ``progress(done, total, note)`` callback drawing a tqdm bar on a terminal's stderr (None
    when disabled or not a terminal); the bar is closed on exit. Display lives here, not in sim/."""
    if not enabled or not sys.stderr.isatty():
        yield None
        return
    from tqdm import tqdm
    bar = tqdm(total=0, desc=desc, leave=False)

    def update(done, total, note=""):
        bar.total = total
        bar.n = done
        if note:
            bar.set_postfix_str(note, refresh=False)
        bar.refresh()
    try:
        yield update
    finally:
        bar.close()


def check_workers(args):
    """``--workers`` as an int >= 1 (or None: all cores), one line otherwise."""
    from .._validate import check_int
    return None if args.workers is None else check_int("workers", args.workers, 1, 1024)


def sim_from_args(args, cycles: int):
    from ..sim.scene import SimSettings
    return SimSettings(period_s=args.period_s, cycles=cycles, timestep_s=args.timestep_s,
                       control_rate_hz=args.control_hz)


def add_sim_args(p):
    """Flags shared by ``mujoco`` and ``compliance-study``: time scales, servo, friction."""
    g = p.add_argument_group("simulation")
    g.add_argument("--period-s", type=real_arg("--period-s", 0.0, 1e4, lo_open=True), default=10.0, help="gait period in seconds (default 10: near quasi-static)")
    g.add_argument("--period", dest="period_s", type=real_arg("--period", 0.0, 1e4, lo_open=True),
                   help=argparse.SUPPRESS)  # old spelling
    g.add_argument("--timestep-s", type=real_arg("--timestep-s", 0.0, 0.05, lo_open=True), default=0.01, help="physics time step (default 0.01 s)")
    g.add_argument("--control-hz", type=real_arg("--control-hz", 0.0, 1e4, lo_open=True), default=50.0, help="control rate (default 50 Hz)")
    g.add_argument("--friction", type=real_arg("--friction", 0.0, 10.0), default=None, help="ground friction coefficient (default 0.3)")
    g.add_argument("--obstacle-friction", type=real_arg("--obstacle-friction", 0.0, 10.0), default=None, help="peg/rock friction (default 0.3)")
    g.add_argument("--cone", choices=("elliptic", "pyramidal"), default="elliptic",
                   help="friction cone (elliptic = isotropic Coulomb, default)")
    g.add_argument("--torque-limit-nm", type=real_arg("--torque-limit-nm", 0.0, 1e3, lo_open=True), default=None, help="servo stall torque (default 1.5 N m)")
    g.add_argument("--workers", type=int_arg("--workers", 1, 1024), default=None, metavar="INT",
                   help="parallel processes (default: all cores)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar (none is drawn off a terminal)")


def add_control_args(p):
    g = p.add_argument_group("compliant control (eq. 6)")
    g.add_argument("--gains", type=_floats("gains", 3), default=None, metavar="M,B,K",
                   help="admittance gains as multiples of the identity (default the paper's 1,8,8)")
    g.add_argument("--nominal-deg", type=_floats("nominal-deg"), default=None, metavar="A_F,A_O",
                   help="constant nominal amplitudes (deg; the paper's 45,45); default: the gait's own")
    g.add_argument("--deadband-nm", type=real_arg("--deadband-nm", 0.0, 1e3), default=None, help="deadband on external torques (N m)")
    g.add_argument("--torque-reference", choices=("baseline", "raw"), default=None,
                   help="external torque = -(servo torque - flat-ground baseline) (default) or -(servo torque)")


def model_from_args(args):
    from ..sim.model import ContactParams, ModelParams, ServoParams
    c = {}
    if args.friction is not None:
        c["ground_friction"] = args.friction
    if args.obstacle_friction is not None:
        c["obstacle_friction"] = args.obstacle_friction
    c["cone"] = args.cone
    servo = ServoParams() if args.torque_limit_nm is None else ServoParams(torque_limit_nm=args.torque_limit_nm)
    return ModelParams(contact=ContactParams(**c), servo=servo)


def control_from_args(args, compliant: bool):
    from ..control import AdmittanceSettings
    kw = {"compliant": compliant}
    if getattr(args, "gains", None) is not None:
        kw["mass"], kw["damping"], kw["stiffness"] = args.gains
    if getattr(args, "nominal_deg", None) is not None:
        kw["nominal_amplitudes_deg"] = args.nominal_deg
    if getattr(args, "deadband_nm", None) is not None:
        kw["deadband_nm"] = args.deadband_nm
    if getattr(args, "torque_reference", None) is not None:
        kw["torque_reference"] = args.torque_reference
    return AdmittanceSettings(**kw)


def register(sub):
    p = sub.add_parser("mujoco", help="run a gait in the MuJoCo physics engine (flat, peg board, rock pile)",
                       description="Open-loop or compliant trials of a gait file in MuJoCo, measured as the "
                                   "paper does (averaged main body axis, per cycle, mean and std over trials).")
    p.add_argument("gait", help="gait file (JSON, the same file `simulate` reads)")
    p.add_argument("--env", default="flat", help="environment: flat (default), pegboard, rockpile")
    from ._common import add_robot_file_arg
    add_robot_file_arg(p)
    p.add_argument("--spacing-bl", type=real_arg("--spacing-bl", 0.0, 10.0, lo_open=True), default=None, help="peg spacing, centre to centre (body lengths)")
    p.add_argument("--peg-diameter-m", type=real_arg("--peg-diameter-m", 0.0, 1.0, lo_open=True), default=None, help="peg diameter (m; default 0.025)")
    p.add_argument("--rock-diameter-bl", type=real_arg("--rock-diameter-bl", 0.0, 5.0, lo_open=True), default=None, help="mean rock diameter (body lengths; default 0.3)")
    p.add_argument("--cycles", type=int_arg("--cycles", 1, 1000), default=None,
                   help="gait cycles per trial (default 3; not with a schedule file, whose segments set them)")
    p.add_argument("--trials", type=int_arg("--trials", 1, 100000), default=1, help="seeded trials, 1 to 100000 (default 1)")
    add_seed_arg(p, help="seed of the trials' start poses and rocks")
    p.add_argument("--compliant", action="store_true", help="compliant omega turn: admittance control, eq. (6)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the metrics of every trial (.json) or trial 1's arrays (.npz)")
    p.add_argument("--save", dest="output", help=argparse.SUPPRESS)  # old spelling
    p.add_argument("--animate", metavar="GIF", help="top-view animation of trial 1 (GIF or MP4)")
    p.add_argument("--frames", metavar="PNG", help="top-view time-lapse of trial 1")
    p.add_argument("--amplitudes", metavar="PNG", help="plot of trial 1's amplitudes and external torques")
    p.add_argument("--video", metavar="GIF", help="MuJoCo-rendered video of trial 1 (needs headless OpenGL)")
    p.add_argument("--mjcf", metavar="XML", help="write trial 1's scene as an MJCF file (opens in MuJoCo's viewer)")
    add_sim_args(p)
    add_scheduler_arg(p)
    add_control_args(p)
    p.set_defaults(func=run)


def environment_from_args(args):
    from ..sim.environments import get_environment
    params = {}
    for flag, key in (("spacing_bl", "spacing_bl"), ("peg_diameter_m", "peg_diameter_m"),
                      ("rock_diameter_bl", "rock_diameter_bl")):
        v = getattr(args, flag, None)
        if v is not None:
            params[key] = v
    return get_environment(args.env, **params)


#: The figure and file outputs of ``mujoco`` (flag dest, option name).
OUTPUTS = (("output", "output"), ("mjcf", "mjcf"), ("frames", "frames"), ("amplitudes", "amplitudes"),
           ("animate", "animate"), ("video", "video"))
#: What each output may be named (checked before any physics: `--frames fr.txt` failed after the
#: trials, and `-o out.png` wrote JSON under a picture's name).
OUTPUT_SUFFIXES = {"output": (".json", ".npz"), "mjcf": (".xml",), "frames": FIGURE_SUFFIXES,
                   "amplitudes": FIGURE_SUFFIXES, "animate": (".gif", ".mp4"), "video": (".gif", ".mp4")}


def _write_outputs(args, ts, gait, robot, env, model):
    from ..sim.scene import build_scene
    first = ts.trials[0]
    if args.output:
        if args.output.endswith(".npz"):
            first.save_npz(args.output)
        else:
            ts.save_json(args.output)
    if args.mjcf:
        build_scene(gait, robot, env, model=model, sim=first.settings,
                    control=first.control, seed=first.seed).save_mjcf(args.mjcf)
    if args.frames:
        from ..sim.plots import plot_trial, save_figure
        save_figure(plot_trial(first), args.frames)
    if args.amplitudes:
        from ..sim.plots import plot_amplitudes, save_figure
        save_figure(plot_amplitudes(first), args.amplitudes)
    if args.animate:
        from ..sim.plots import animate_trial
        animate_trial(first, args.animate)
    if args.video:
        from ..sim.render import render_video
        render_video(first, args.video)


def summary_line(ts, cycles: int) -> str:
    """One line: mean +- std over the usable trials and the count of every status."""
    first = ts.trials[0]
    counts = (f"{ts.count('ok')} ok, {ts.stuck_trials} stuck, {ts.n_wrong_way} wrong way, "
              f"{ts.n_unstable} unstable")
    if not ts.usable:
        return f"{first.environment.NAME}, {first.mode}: no usable trial ({counts})"
    return (f"{first.environment.NAME}, {first.mode}: {ts.mean_deg:+.2f} +- {ts.std_deg:.2f} deg per cycle "
            f"(counter-clockwise positive) over {len(ts.usable)} of {len(ts.trials)} trial(s) of {cycles} "
            f"cycle(s); {counts}")


def _notes(ts, sim):
    if ts.stuck_trials:
        sys.stderr.write(f"omegaturn: note: {ts.stuck_trials} trial(s) got stuck (a cycle turning less than "
                         f"{sim.stuck_deg:g} deg)\n")
    if ts.n_wrong_way:
        sys.stderr.write(f"omegaturn: note: {ts.n_wrong_way} trial(s) turned the wrong way by more than "
                         f"{sim.stuck_deg:g} deg per cycle\n")
    if ts.n_unstable:
        bad = next(r for r in ts.trials if r.unstable)
        sys.stderr.write(f"omegaturn: warning: {ts.n_unstable} trial(s) unstable, left out of the mean "
                         f"(seed {bad.seed}: {bad.message})\n")


def _check_writers(args) -> None:
    """What the animation and video writers need, before any physics (they failed after the trial,
    its other outputs written): ffmpeg for an .mp4, a renderer for --video."""
    from ._common import check_mp4_writer
    for flag in ("animate", "video"):
        check_mp4_writer(getattr(args, flag), f"--{flag}")
    if args.video:
        from ..sim.render import check_renderer
        check_renderer()


def run(args) -> int:
    from ..io import load_gait
    from ..sim.stability import UnstableSimulationError
    _require_sim()
    from ..sim.trials import run_trials

    for dest, name in OUTPUTS:  # every output path is checked before any physics runs ('' too)
        if getattr(args, dest) is not None:
            output_path(getattr(args, dest), flag="--" + name, suffixes=OUTPUT_SUFFIXES[dest])
    _check_writers(args)
    workers = check_workers(args)
    from ..schedule import is_schedule_file
    if is_schedule_file(args.gait):  # issue 13: open-loop trials of a schedule (commands._schedule)
        from ._schedule import mujoco_schedule_command
        if args.cycles is not None:  # it was ignored (the segments' cycles run)
            raise InputError("--cycles: not with a schedule file (its segments set the cycles)")
        return mujoco_schedule_command(args, environment_from_args(args), sim_from_args(args, 3),
                                       model_from_args(args))
    args.cycles = 3 if args.cycles is None else args.cycles
    for dest, flag in (("gains", "--gains"), ("deadband_nm", "--deadband-nm"), ("torque_reference", "--torque-reference")):
        if getattr(args, dest, None) is not None and not args.compliant:  # the open loop ignored it
            raise InputError(f"{flag}: only with --compliant (it would be ignored)")
    gait, robot = load_gait(args.gait)
    from ._common import robot_spec_from_args
    robot = robot_spec_from_args(args, robot)
    env = environment_from_args(args)
    sim = sim_from_args(args, args.cycles)
    model = model_from_args(args)
    control = control_from_args(args, args.compliant)
    with progress_bar(f"{env.NAME} {'compliant' if args.compliant else 'open-loop'}",
                      enabled=not args.no_progress) as bar, scheduler_from_args(args):
        ts = run_trials(gait, robot, env, trials=args.trials, seed=args.seed, model=model, sim=sim,
                        control=control, workers=workers, progress=bar)
    _write_outputs(args, ts, gait, robot, env, model)
    if args.json:
        print(json.dumps(ts.to_dict(), indent=1))
    else:
        print(summary_line(ts, args.cycles))
    _notes(ts, sim)
    if not ts.usable:
        raise UnstableSimulationError(f"all {len(ts.trials)} MuJoCo trial(s) unstable: {ts.trials[0].message}")
    return 0
