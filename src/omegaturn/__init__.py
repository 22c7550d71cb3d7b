"""omegaturn: design, optimize, simulate and run turning gaits for limbless robots.

Implements the quasi-static model, geometric design tools and physics-engine studies of
"Generalized Omega Turn Gait Enables Agile Limbless Robot Turning in Complex Environments"
(Wang, Chong et al.). SI units and radians inside; degrees only at the edges.
"""

__version__ = "0.1.0"

#: The package's front names and the module of each, imported on first use (PEP 562): ``import
#: omegaturn`` (and so the command line, before it can handle Ctrl-C) loads nothing heavy.
_FRONT = {"Robot": ".robot", "TwoWave": ".gaits", "Geometric": ".gaits", "Serpenoid": ".gaits", "Offset": ".gaits",
          "TEMPLATES": ".gaits", "Coulomb": ".media", "AnisotropicCoulomb": ".media", "Viscous": ".media",
          "SolverSettings": ".quasistatic", "SimulationResult": ".quasistatic", "simulate": ".quasistatic",
          "rotation_per_cycle": ".quasistatic"}

__all__ = ["Robot", "TwoWave", "Geometric", "Serpenoid", "Offset", "TEMPLATES", "Coulomb",
           "AnisotropicCoulomb", "Viscous", "SolverSettings", "SimulationResult", "simulate",
           "rotation_per_cycle", "__version__"]


def __getattr__(name):
    """A front name, or a subpackage or module (``omegaturn.quasistatic`` after ``import omegaturn``,
    as when the front names were imported eagerly), imported on first use."""
    import importlib
    if name in _FRONT:
        value = getattr(importlib.import_module(_FRONT[name], __name__), name)
    elif name.isidentifier() and not name.startswith("__"):
        try:
            value = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise  # the module exists and failed to import something else
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
