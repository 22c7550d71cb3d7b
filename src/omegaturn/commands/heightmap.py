"""``omegaturn heightmap``: height function and feasibility map of a sub-shape space (Fig. 2)."""

from __future__ import annotations

ORDER = 40

import argparse
import json
import math

from .._validate import InputError, check_int, check_real
from ._common import add_robot_file_arg, add_solver_args, int_arg, real_arg, robot_spec_from_args, solver_settings

#: Shape parameters used when no ``--gait`` is given: the repository's example omega turn
#: (examples/omega_turn.json), which fixes the two simple functions not drawn.
DEFAULT_GAIT = {"a_f_deg": 38.0, "gamma": 0.14, "phi_f_deg": 154.0, "A_o_deg": 45.0,
                "phi_o_deg": -149.0, "psi_deg": 135.0}


def add_output_arg(p, metavar: str, what: str):
    """``-o/--output`` (required; checked by :func:`output_path`) with the old ``--out`` as a
    hidden alias of the same ``dest``."""
    p.add_argument("-o", "--output", metavar=metavar, help=f"{what} (required)")
    p.add_argument("--out", dest="output", help=argparse.SUPPRESS)


def output_path(args, *, name: str = "output", suffixes: tuple[str, ...] | None = None):
    """The checked ``-o/--output`` path (one-line InputError when missing, unusable or, with
    ``suffixes``, not ending with one of them)."""
    from ._common import output_path as checked
    if not args.output:
        raise InputError(f"{name}: give the file to write with -o/--output")
    return checked(args.output, flag=name, suffixes=suffixes)


def add_robot_args(p, *, defaults_from_gait: bool):
    """--joints, --k-f, --k-o, --theta-max-deg and the link size (old --theta-max hidden)."""
    note = " (default: the gait file's)" if defaults_from_gait else ""
    add_robot_file_arg(p, defaults_from_gait=defaults_from_gait)
    p.add_argument("--joints", type=int_arg("--joints", 3, 200), default=None, help=f"number of yaw joints N >= 3{note or ' (default 8)'}")
    p.add_argument("--k-f", type=real_arg("--k-f", 0.0, 10.0), default=None, help=f"forward-wave spatial frequency{note or ' (default 1.5)'}")
    p.add_argument("--k-o", type=real_arg("--k-o", 0.0, 10.0), default=None, help=f"omega-wave spatial frequency{note or ' (default 1)'}")
    p.add_argument("--theta-max-deg", dest="theta_max", type=real_arg("--theta-max-deg", 0.0, 180.0, lo_open=True, hi_open=True), default=None, metavar="DEG",
                   help=f"joint limit theta_max in degrees, in (0, 180){note or ' (default 90)'}")
    p.add_argument("--theta-max", dest="theta_max", type=real_arg("--theta-max", 0.0, 180.0, lo_open=True, hi_open=True), help=argparse.SUPPRESS)
    p.add_argument("--link-length-m", type=real_arg("--link-length-m", 0.0, 10.0, lo_open=True), default=None, help="link length (m, default 0.14)")
    p.add_argument("--link-width-m", type=real_arg("--link-width-m", 0.0, 10.0, lo_open=True), default=None, help="link width (m, default 0.05)")


def robot_from_args(args, base=None, n_joints=None):
    """The Robot of the flags, on top of ``base`` (e.g. a gait file's robot; ``--robot`` replaces it)."""
    from ..robot import Robot
    kw = {}
    if getattr(args, "robot_spec", None) is not None:
        base = robot_spec_from_args(args, base, n_joints=n_joints)
        n_joints = None
    if n_joints is not None:
        kw["n_joints"] = n_joints
    if args.theta_max is not None:
        kw["theta_max"] = math.radians(check_real("theta_max_deg", args.theta_max, 0.0, 180.0,
                                                  lo_open=True, hi_open=True, unit="deg"))
    for k in ("link_length_m", "link_width_m"):
        if getattr(args, k) is not None:
            kw[k] = getattr(args, k)
    return Robot(**kw) if base is None else base.with_(**kw)


def joints_from_args(args, default=8):
    if args.joints is None:
        if getattr(args, "robot_spec", None) is not None:  # the joints of --robot, in the same range
            from ..robots import get_robot
            n = get_robot(args.robot_spec).n_joints
            if not 3 <= n <= 200:
                from .._validate import InputError
                raise InputError(f"--robot: {args.robot_spec} has {n} yaw joints; the two-wave template needs 3 to 200")
            return n
        return default
    return check_int("joints", args.joints, 3, 200)


def register(sub):
    p = sub.add_parser("heightmap", help="height function and feasibility map of a sub-shape space (Fig. 2)",
                       description="Rotational height function (curl of the local connection) and "
                                   "feasibility map on a 2-D sub-shape space of the two-wave template, "
                                   "with the gait's path, the enclosed region and its surface integral.")
    p.add_argument("--space", default="tau_o,A_o",
                   help="tau_f,A_f | tau_o,A_o | tau_f,tau_o | all (default tau_o,A_o)")
    p.add_argument("--gait", metavar="JSON", help="two-wave gait file giving the other two simple functions "
                                                  "and the path (default: the example omega turn's parameters)")
    add_robot_args(p, defaults_from_gait=True)
    p.add_argument("--grid", type=int_arg("--grid", 8, 1024), default=64, help="grid points per axis, 8 to 1024 (default 64)")
    p.add_argument("--amplitude-range", type=real_arg("--amplitude-range", 0.1, 720.0), default=None, metavar="DEG",
                   help="half-width of an amplitude axis in degrees (default: max(theta_max, 1.1 x path))")
    p.add_argument("--linearization", default="harmonic", help="harmonic (default) or axes; see the README")
    add_output_arg(p, "PNG", "figure to write")
    p.add_argument("--save", metavar="NPZ", help="also write the grids and height functions (.npz)")
    p.add_argument("--json", action="store_true", help="print the predictions as JSON")
    add_solver_args(p)
    p.set_defaults(func=run)


def _gait_and_robot(args):
    from ..gaits import TwoWave
    from ..geometry.shape_space import as_two_wave
    from ..io import gait_from_dict, load_gait
    if args.gait:
        gait, robot = load_gait(args.gait)
        gait = as_two_wave(gait)
        for flag, name, have in (("--joints", "joints", gait.n_joints), ("--k-f", "k_f", gait.k_f),
                                 ("--k-o", "k_o", gait.k_o)):
            v = getattr(args, name)
            if v is not None and not math.isclose(float(v), float(have)):
                raise InputError(f"{name}: {flag} {v:g} differs from the gait file's {have:g}")
        return gait, robot_from_args(args, robot)
    n = joints_from_args(args)
    k_f = 1.5 if args.k_f is None else args.k_f
    k_o = 1.0 if args.k_o is None else args.k_o
    gait, _ = gait_from_dict(dict(template="two-wave", joints=n, k_f=k_f, k_o=k_o, **DEFAULT_GAIT))
    assert isinstance(gait, TwoWave)
    return gait, robot_from_args(args, n_joints=n)


def run(args) -> int:
    from .._validate import check_choice
    from ..geometry.feasibility import feasibility_map
    from ..geometry.height import height_function
    from ..geometry.shape_space import SPACES, get_space
    from ..media import parse_medium
    from ..quasistatic import rotation_per_cycle

    gait, robot = _gait_and_robot(args)
    grid = check_int("grid", args.grid, 8, 1024)
    spaces = list(SPACES) if args.space.strip() == "all" else [get_space(args.space).name]
    amp = None if args.amplitude_range is None else math.radians(
        check_real("amplitude_range_deg", args.amplitude_range, 0.0, 720.0, lo_open=True, unit="deg"))
    check_choice("linearization", args.linearization, ("harmonic", "axes"))
    law = parse_medium(args.medium)
    solver = solver_settings(args)
    from ._common import FIGURE_SUFFIXES
    output_path(args, suffixes=FIGURE_SUFFIXES)
    if args.save is not None:  # '' too; a .npz archive under a picture's name replaced the figure
        from ._common import output_path as checked
        checked(args.save, flag="--save", suffixes=(".npz",))
    rot, ok = rotation_per_cycle([gait], robot, law, solver)
    integrated = math.degrees(float(rot[0])) if bool(ok[0]) else None
    hfs, fms, out = [], [], {}
    for s in spaces:
        hf = height_function(s, gait, robot, grid=grid, amplitude_range=amp, medium=law, solver=solver,
                             linearization=args.linearization)
        fm = feasibility_map(s, gait, robot, x1=hf.x1, x2=hf.x2)
        hfs.append(hf)
        fms.append(fm)
        d = hf.predict().to_dict()
        d["integrated_deg"] = integrated
        d["infeasible_fraction"] = float(1 - fm.feasible.mean())
        out[s] = d
    # nothing is drawn, saved or printed from balances that did not converge (exit 3)
    failed = [f"{{{s}}} {hf.message}" for s, hf in zip(spaces, hfs) if not hf.converged]
    if integrated is None:
        failed.append("the integrated rotation's force balance did not converge")
    if failed:
        from ..quasistatic import NotConvergedError
        raise NotConvergedError("heightmap: " + "; ".join(failed) + " (try more --steps or another --medium)")
    from ..geometry.plots import plot_spaces, plot_sub_space, save_figure
    fig = (plot_sub_space(hfs[0], fms[0], integrated_deg=integrated) if len(hfs) == 1
           else plot_spaces(hfs, fms, integrated_deg=integrated))
    save_figure(fig, args.output)
    if args.save:
        import numpy as np

        from .._fsio import atomic_path
        arrays = {}
        for s, hf, fm in zip(spaces, hfs, fms):
            key = s.replace(",", "_")
            arrays.update({f"{key}_x1": hf.x1, f"{key}_x2": hf.x2, f"{key}_height": hf.height,
                           f"{key}_connection": hf.connection.A, f"{key}_joint_margin": fm.joint_margin,
                           f"{key}_clearance": fm.clearance})
        with atomic_path(args.save, name="save") as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, summary=json.dumps(out), **arrays)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for s, d in out.items():
            pred = f"{d['predicted_deg']:+.2f} deg"
            print(f"{{{s}}}: predicted {pred} (surface integral {d['surface_integral_deg']:+.2f}, "
                  f"reference line {d['reference_deg']:+.2f}), infeasible shapes "
                  f"{100 * d['infeasible_fraction']:.0f}%")
        print(f"integrated rotation per cycle: {integrated:+.2f} deg")
        print(f"wrote {args.output}")
    return 0
