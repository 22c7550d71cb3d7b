"""``omegaturn explore [GAIT.json]``: the gait explorer, a local web page (optional extra ``explore``)."""

from __future__ import annotations

ORDER = 15

from ._common import add_robot_file_arg, int_arg, robot_spec_from_args


def register(sub):
    p = sub.add_parser("explore", help="explore a gait in the browser: sliders, live motion, limits, actions",
                       description="Serve the gait explorer (Panel/Bokeh) and open it in the browser: move a "
                                   "slider and see the body turn, the turning angle, the joint limit and "
                                   "self-collision, the height function; optimize, mirror, load/save, export. "
                                   "Binds to 127.0.0.1 (this machine only) unless --host is given. Stop it "
                                   "with Ctrl-C. Exit code 0: stopped (Ctrl-C while serving); 2: bad input "
                                   "(file, port in use, missing panel); 130: interrupted while starting.")
    p.add_argument("gait", nargs="?", help="gait file to start from (default: the two-wave example omega turn)")
    p.add_argument("--port", type=int_arg("--port", 1, 65535), default=5006, metavar="INT",
                   help="TCP port (default 5006)")
    p.add_argument("--host", default="127.0.0.1", metavar="HOST",
                   help="address to bind (default 127.0.0.1, this machine only); e.g. 0.0.0.0 exposes the "
                        "explorer to every machine that can reach this one: see the README's warning")
    p.add_argument("--no-browser", action="store_true", help="only print the address; do not open a browser")
    p.add_argument("--medium", default="coulomb", metavar="SPEC",
                   help="starting force law (a spec of --medium elsewhere; default coulomb)")
    add_robot_file_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import sys

    from .._validate import InputError, show
    try:
        import panel  # noqa: F401
    except ImportError:
        raise InputError("explore: needs Panel; install the optional extra with `pip install omegaturn[explore]`") \
            from None
    from ..explore.state import MEDIUM_CHOICES, ExplorerInputs
    from ..io import read_json_file
    from ..media import parse_medium

    parse_medium(args.medium)  # a bad spec fails here, in one line
    if args.medium not in MEDIUM_CHOICES:
        raise InputError(f"medium: the explorer offers {', '.join(MEDIUM_CHOICES)}; got {show(args.medium)}")
    host = args.host.strip()
    # a name longer than DNS allows (253 characters, labels of 63: RFC 1035) fails in the idna codec
    if not host or any(c.isspace() for c in host) or len(host) > 253 or \
            any(len(label) > 63 for label in host.split(".")):
        raise InputError(f"host: expected an address such as 127.0.0.1 or 0.0.0.0, got {show(args.host)}")
    if args.gait:
        d = read_json_file(args.gait, what="gait file")
        if not isinstance(d, dict):
            raise InputError(f"gait file {show(args.gait)}: expected a JSON object at the top level")
        inputs = ExplorerInputs.from_file_dict(d, medium=args.medium)
        notice = f"loaded {show(args.gait)}"
    else:
        inputs = ExplorerInputs.example(medium=args.medium)
        notice = None
    robot_source = None
    if getattr(args, "robot_spec", None) is not None:
        # as --robot elsewhere: a gait file's joint count must match; the example takes the robot's
        robot = robot_spec_from_args(args, n_joints=inputs.param_dict["joints"] if args.gait else None)
        inputs = inputs.with_robot(robot)
        inputs.build()  # e.g. a joint count the template cannot take: one line
        from ..robots import PRESETS
        if args.robot_spec not in PRESETS:
            import os
            robot_source = (robot, f"file {show(os.path.basename(str(args.robot_spec)))}")
    from ..explore.server import serve

    def ready(url):
        print(f"omegaturn explorer at {url}  (Ctrl-C stops it)", flush=True)
        if host not in ("127.0.0.1", "localhost", "::1"):
            sys.stderr.write(f"omegaturn: warning: --host {host}: anyone who can reach this machine on port "
                             f"{args.port} can use the explorer (no password, no encryption)\n")

    try:
        serve(inputs, port=args.port, host=host, show=not args.no_browser, notice=notice, ready=ready,
              robot_source=robot_source)
    except OSError as e:
        raise InputError(f"port: cannot listen on {host}:{args.port} ({e.strerror or e})") from None
    except UnicodeError as e:  # a host name the idna codec refuses
        raise InputError(f"host: {show(host)} is not a host name ({e})") from None
    return 0
