"""Gait design: constrained maximization of the turning angle per cycle.

What its numbers mean: a parameter vector ``x`` holds a gait family's parameters in SI units
(radians for angles), in the order of its family's ``names``; the objective is the signed
rotation per cycle (rad inside, ``_deg`` at the edges, counter-clockwise positive) of the
quasi-static model, whose *magnitude* is maximized; feasibility means a joint-limit margin >=
``min_joint_margin`` and a self-collision clearance >= ``min_clearance_m`` at every phase (checked
on a fine grid with zoomed minima). Tests: ``tests/test_geometry_optimize.py`` (feasibility,
never worse than a start, determinism for any worker count, files) and ``tests/test_design.py``.

* :mod:`.settings`: :class:`OptimizeSettings` (budgets, requirements);
* :mod:`.parameters`: the vector <-> gait map of each family (:class:`GaitFamily`,
  :class:`OffsetFamily`, :class:`CallableFamily`), with names, bounds and the neutral point, and
  :mod:`.two_wave_family`: :class:`TwoWaveFamily`, the two-wave template's, compiled;
* :mod:`.problem`: objective, constraints on the phase grid, the fine check, and
  :mod:`.derivatives`: their gradients, batched across points;
* :mod:`.local` and :mod:`.search`: the constrained multi-start engine :func:`maximize_turning`
  (Sobol starts, screening runs, full SLSQP runs with the exact gradients of
  :mod:`omegaturn.quasistatic.gradient`; ``tests/test_gradient.py``, ``tests/test_design_search.py``),
  and :mod:`.lockstep`: the screening runs advanced together, their points evaluated in batches
  (``tests/test_design_lockstep.py``);
* :mod:`.height_method`: the paper's iterative height-function method;
* :mod:`.two_wave`: the two-wave front end :func:`optimize_two_wave`.
"""

from .parameters import FAMILIES, TWO_WAVE_PARAMS, CallableFamily, GaitFamily, OffsetFamily
from .search import TurningOptimum, maximize_turning
from .settings import OptimizeSettings
from .two_wave import OptimizationResult, optimize_two_wave
from .two_wave_family import TwoWaveFamily, two_wave_bounds

__all__ = ["OptimizeSettings", "GaitFamily", "TwoWaveFamily", "OffsetFamily", "CallableFamily", "FAMILIES",
           "TWO_WAVE_PARAMS", "two_wave_bounds", "TurningOptimum", "maximize_turning",
           "OptimizationResult", "optimize_two_wave"]
