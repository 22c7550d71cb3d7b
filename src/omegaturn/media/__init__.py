"""Force laws (media) and their registry."""

from .base import MEDIA, ForceLaw, get_medium, register_medium
from .coulomb import AnisotropicCoulomb, Coulomb, Viscous
from .rft import GranularRFT

__all__ = ["MEDIA", "ForceLaw", "get_medium", "register_medium", "Coulomb", "AnisotropicCoulomb",
           "Viscous", "GranularRFT", "parse_medium"]


def parse_medium(spec: str | None) -> ForceLaw:
    """A medium from a CLI spec: ``NAME`` or ``NAME:ARG`` (the argument's meaning is the law's).

    Parameters
    ----------
    spec : str or None
        ``coulomb``, ``anisotropic``, ``viscous`` or ``granular[:PRESET|FILE.csv]``; ``None`` (or
        ``""``) gives the default, isotropic Coulomb friction (the paper's hard ground).

    Returns
    -------
    ForceLaw
        The medium.

    Raises
    ------
    InputError
        One line naming the spec and the allowed names.

    Examples
    --------
    >>> from omegaturn.media import parse_medium
    >>> parse_medium("viscous")
    Viscous(c_t=1.0, c_n=2.0)
    """
    if spec is None or spec == "":
        return Coulomb()
    name, _, arg = spec.partition(":")
    cls = get_medium(name)
    if arg:
        from_spec = getattr(cls, "from_spec", None)
        if from_spec is None:
            from .._validate import InputError, show
            raise InputError(f"medium: {show(name)} takes no ':' argument (got {show(spec)})")
        return from_spec(arg)
    return cls()
