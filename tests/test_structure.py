"""The shape of the code (issue 11), checked so that it stays: one subject per module, short
functions, no import circle, and no import from a lower layer to a higher one.

Layers, lowest first (a module may import its own layer and those below it):

0. ``_validate``, ``_registry``, ``_fsio``, ``_compiled``, ``_jobs``, ``cluster``, ``_signals``: plumbing (``cluster``: the Dask backend of the job runner; ``_signals``: SIGTERM handled as Ctrl-C);
   ``_clearance``: the rectangle-clearance arithmetic of ``robot.self_collision_clearance`` (numpy)
1. ``robot``, ``gaits``, ``media``, ``actuators``: the robot, the gait templates, the force laws and the servo data
2. ``quasistatic``: the solver (joint angles -> body velocity -> trajectory -> metrics)
3. ``geometry``: geometric mechanics (connection, height functions, feasibility maps)
4. ``design``, ``control``, ``export``, ``io``: gait design, the controller, commands out, files
5. ``sim``: the MuJoCo physics engine; ``robots``: presets and MJCF/URDF import (read by MuJoCo);
   ``hardware``: servos, the Dynamixel runner and its emulator; ``schedule``: gait sequences with
   transitions (simulated, exported, run in MuJoCo)
6. ``studies``, ``plots`` (and the ``plots`` modules of the packages): experiments, figures;
   ``planning``: turning atlas, turn by angle, the lattice planner (on schedules and the optimizer)
7. ``report``, ``explore`` (the browser app); 8. ``commands``, ``cli``, ``_entry`` (the console script): the edges

The few upward imports that remain are listed in ``ALLOWED_UP`` with the reason.
"""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1] / "src" / "omegaturn"

LAYER = {"_validate": 0, "_registry": 0, "_fsio": 0, "_compiled": 0, "_jobs": 0, "_threads": 0, "cluster": 0,
         "_signals": 0,
         "_clearance": 0,
         "robot": 1, "gaits": 1, "media": 1, "actuators": 1, "quasistatic": 2, "geometry": 3,
         "design": 4, "control": 4, "export": 4, "io": 4, "sim": 5, "robots": 5, "hardware": 5, "schedule": 5,
         "studies": 6, "plots": 6, "planning": 6,
         "report": 7, "explore": 7, "commands": 8, "cli": 8, "_entry": 8, "__init__": 9}

ALLOWED_UP = {
    # ``from .. import __version__`` (the package's version names the code in cache keys)
    ("_jobs", "__init__"), ("studies", "__init__"), ("cli", "__init__"),
    # the deprecated face of the optimizer's old home, kept for one release
    ("geometry", "design"),
    # ``.plot()`` of a result delegates to the plotting module, imported when called
    ("quasistatic", "plots"), ("geometry", "plots"), ("sim", "plots"),
}

#: Modules allowed over 500 lines: compiled kernels whose docstring gives the reason.
KERNEL_MAX_LINES = 700


def _modules():
    for f in sorted(ROOT.rglob("*.py")):
        rel = f.relative_to(ROOT.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield f, ".".join(parts)


def _top(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(f, mod, *, module_level_only):
    pkg = mod if f.name == "__init__.py" else mod.rsplit(".", 1)[0]
    tree = ast.parse(f.read_text())
    nodes = tree.body if module_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.startswith("omegaturn"):
                target = node.module
            else:
                continue
            yield target
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("omegaturn"):
                    yield a.name


def test_every_package_is_in_a_layer():
    tops = {_top(m) for _, m in _modules()}
    assert tops <= set(LAYER), f"add these to LAYER (and the module docstring): {tops - set(LAYER)}"


def test_no_import_from_a_lower_layer_to_a_higher_one():
    up = set()
    for f, mod in _modules():
        for target in _imports(f, mod, module_level_only=False):
            a, b = _top(mod), _top(target)
            if a != b and LAYER.get(b, -1) > LAYER[a] and (a, b) not in ALLOWED_UP:
                up.add(f"{mod} -> {target}")
    assert not up, "imports that climb back up the layers:\n" + "\n".join(sorted(up))


def test_no_import_circle_between_modules():
    mods = dict((m, f) for f, m in _modules())
    graph = {}
    for m, f in mods.items():
        deps = set()
        for t in _imports(f, m, module_level_only=True):
            # ``from .pkg import name`` may name a submodule or an attribute: resolve to a module
            deps.add(t if t in mods else t.rsplit(".", 1)[0] if t.rsplit(".", 1)[0] in mods else t)
        graph[m] = {d for d in deps if d in mods and d != m}

    def package_of(m, d):  # a package importing its own submodules is not a circle
        return d.startswith(m + ".") or m.startswith(d + ".")

    state, cycles = {}, []

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for d in graph[m]:
            if package_of(m, d):
                continue
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack)
        stack.pop()
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [])
    assert not cycles, "import circles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_modules_are_short_and_kernels_say_why():
    long = []
    for f, mod in _modules():
        n = f.read_text().count("\n")
        doc = ast.get_docstring(ast.parse(f.read_text())) or ""
        if n > 500 and not (n <= KERNEL_MAX_LINES and "numba" in doc.lower()):
            long.append(f"{mod}: {n} lines")
    assert not long, long


def test_functions_are_short_outside_kernels():
    long = []
    for f, mod in _modules():
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                kernel = any(isinstance(d, (ast.Name, ast.Call, ast.Attribute)) and "njit" in ast.unparse(d)
                             for d in node.decorator_list)
                if n > 80 and not kernel:
                    long.append(f"{mod}.{node.name}: {n} lines")
    assert not long, long


def test_every_kernel_compiles_through_the_one_decorator():
    """``omegaturn._compiled.njit`` is the package's one way to compile (``cache=True``, no
    fastmath): no other module imports numba's ``njit``/``jit`` or calls ``numba.njit``."""
    offenders = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.name == "_compiled.py":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "numba":
                offenders.append(f"{path.relative_to(ROOT)}: from numba import ...")
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "numba" \
                    and node.attr in ("njit", "jit", "vectorize", "guvectorize"):
                offenders.append(f"{path.relative_to(ROOT)}: numba.{node.attr}")
    assert not offenders, offenders


def test_every_numeric_flag_is_checked_when_parsed():
    """A flag read with plain ``int`` or ``float`` is checked later by the library, whose message
    names the library's field and range, not the flag (a review: "k_o: 10.5 is out of range" for
    ``--k-o-max 11``, a 64-bit range for ``--joints``); ``int_arg``/``real_arg`` name the flag and
    its range, and ``tests/test_bad_input.py`` then tries bad numbers on every one of them."""
    import re
    bad = [f"{f.name}:{i}" for f in sorted((ROOT / "commands").glob("*.py"))
           for i, line in enumerate(f.read_text().splitlines(), 1)
           if re.search(r"type=(int|float)\b", line) and "SUPPRESS" not in line]
    assert not bad, bad
