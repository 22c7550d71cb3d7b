"""MuJoCo simulation of the robot in flat, peg-board and rock-pile environments (optional extra).

This package is the only place in omegaturn that imports ``mujoco`` (``pip install omegaturn[sim]``).
Modules: :mod:`.model` (the robot as an MjSpec), :mod:`.environments` (registry of named scene
builders; the rock pile in :mod:`.rockpile`), :mod:`.scene` (settings and the compiled scene), :mod:`.trial` (one trial and its
measurement), :mod:`.trials` (seeded trials over processes, statistics), :mod:`.stability` (MuJoCo
warnings, NaN, trial status), :mod:`.runner` (the older face of the three), :mod:`.measure`
(heading and stuck detection, plain numpy), :mod:`.plots` (top-view figures and animations), :mod:`.render` (MuJoCo's
own renderer where headless OpenGL works). The compliant controller is :mod:`omegaturn.control`
(plain numpy, usable on a real robot).
"""

# With Ctrl-C held back: the import starts a ``python -c`` child (the glfw package probing its
# library's version), which a terminal's Ctrl-C in that instant made print a 6-23 line "Fatal
# Python error" under the command's one line; the Ctrl-C reaches this process after the import.
try:
    from .._jobs import ctrl_c_blocked as _blocked
    with _blocked():
        import mujoco as _mujoco  # noqa: F401
except ImportError as _e:  # pragma: no cover - only without the extra
    raise ImportError("omegaturn.sim needs MuJoCo: pip install omegaturn[sim] (or pip install mujoco)") from _e

from .environments import ENVIRONMENTS, FlatGround, PegBoard, get_environment, register_environment
from .rockpile import RockPile  # registers "rockpile"
from .model import ContactParams, ModelParams, ServoParams
from .scene import OPEN_LOOP, SimSettings, build_scene
from .stability import STATUSES, UnstableSimulationError
from .trial import TrialResult, expected_turn_sign, flat_baseline, run_trial
from .trials import TrialSet, run_trials, trial_seeds, trial_statistics

__all__ = ["ENVIRONMENTS", "FlatGround", "PegBoard", "RockPile", "get_environment", "register_environment",
           "ContactParams", "ModelParams", "ServoParams", "OPEN_LOOP", "SimSettings", "TrialResult", "TrialSet",
           "build_scene", "flat_baseline", "run_trial", "run_trials", "trial_seeds", "trial_statistics",
           "expected_turn_sign", "STATUSES", "UnstableSimulationError"]
