"""Generated hostile inputs (hypothesis): whatever a gait file or a granular table holds, the CLI
answers with a result (exit 0), one error line (exit 2) or "not converged" (exit 3), never a
traceback.

Three generators: gait files built from random JSON values (deep, huge, non-finite, wrong types,
odd keys) placed in a valid file; byte-level mutations of a valid gait file (flips, insertions,
deletions, repeats: invalid UTF-8, broken JSON, duplicate keys); and byte-level mutations of a
granular CSV table. Each example runs ``omegaturn.cli.main`` in-process.
"""

import contextlib
import io
import json
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omegaturn.cli import main
from omegaturn.media.rft import preset_table

GOOD = {"template": "two-wave", "joints": 8, "k_f": 1.5, "k_o": 1.0, "a_f_deg": 30.0, "gamma": 0.5,
        "phi_f_deg": 0.0, "A_o_deg": 40.0, "phi_o_deg": 0.0, "psi_deg": 90.0}
KEYS = list(GOOD) + ["link_length_m", "link_width_m", "theta_max_deg", "link_mass_kg", "link_masses_kg",
                     "notes", "optimization"]
MAX_LINE = 240  # as in test_bad_input.py
FUZZ = settings(max_examples=120, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# JSON value *text*, so the generator can write what json.dumps cannot (5000-digit integers, NaN)
_number_text = st.one_of(
    st.integers(-10**6, 10**6).map(str),
    st.integers(1, 6000).map(lambda n: "9" * n),                      # up to 6000 digits
    st.floats(allow_nan=True, allow_infinity=True).map(lambda x: json.dumps(x)),  # NaN, Infinity
    st.sampled_from(["1e308", "1e309", "-1e999", "5e-324", "0.0", "-0", "1E400"]),
)
_leaf_text = st.one_of(_number_text, st.sampled_from(["true", "false", "null"]),
                       st.text(max_size=30).map(json.dumps))
_value_text = st.recursive(
    _leaf_text,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
        st.lists(st.tuples(st.text(max_size=8), inner), max_size=4).map(
            lambda kv: "{" + ", ".join(f"{json.dumps(k)}: {v}" for k, v in kv) + "}"),
        st.integers(60, 3000).map(lambda d: "[" * d + "]" * d),       # deep nesting
    ),
    max_leaves=8,
)


def _run(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:  # argparse
            code = e.code
    return code, out.getvalue(), err.getvalue()


def _check(code: int, out: str, err: str):
    assert code in (0, 2, 3), (code, err[:300])
    assert "Traceback" not in err
    if code == 2:
        lines = err.strip("\n").split("\n")
        assert len(lines) == 1 and lines[0].startswith("omegaturn: error: "), err[:300]
        assert len(lines[0]) <= MAX_LINE, lines[0]
        assert out == ""
    if code == 0:
        assert json.loads(out)["converged"] is True


def _simulate_bytes(data: bytes, *, medium_table: bytes | None = None):
    with tempfile.TemporaryDirectory() as d:
        gait = Path(d) / "g.json"
        gait.write_bytes(data)
        argv = ["simulate", str(gait), "--json", "--steps", "16"]
        if medium_table is not None:
            table = Path(d) / "t.csv"
            table.write_bytes(medium_table)
            argv += ["--medium", f"granular:{table}"]
        _check(*_run(argv))


@pytest.mark.slow(reason="fuzzes generated gait files")
@FUZZ
@given(key=st.one_of(st.sampled_from(KEYS), st.text(max_size=12)), value=_value_text)
def test_random_json_values_in_a_gait_file(key, value):
    body = ", ".join(f"{json.dumps(k)}: {json.dumps(v)}" for k, v in GOOD.items() if k != key)
    _simulate_bytes(("{" + body + (", " if body else "") + f"{json.dumps(key)}: {value}" + "}").encode())


def _mutate(data: bytes, ops) -> bytes:
    b = bytearray(data)
    for kind, pos, arg in ops:
        i = pos % (len(b) + 1)
        if kind == "flip" and b:
            b[i % len(b)] ^= 1 << (arg % 8)
        elif kind == "insert":
            b[i:i] = bytes([arg % 256]) * (1 + arg % 3)
        elif kind == "delete":
            del b[i:i + 1 + arg % 8]
        elif kind == "repeat":
            b[i:i] = b[i:i + 1 + arg % 40]
    return bytes(b)


_ops = st.lists(st.tuples(st.sampled_from(["flip", "insert", "delete", "repeat"]),
                          st.integers(0, 10**6), st.integers(0, 10**6)), min_size=1, max_size=6)


@pytest.mark.slow(reason="fuzzes generated gait files")
@FUZZ
@given(ops=_ops)
def test_byte_mutations_of_a_gait_file(ops):
    _simulate_bytes(_mutate(json.dumps(GOOD).encode(), ops))


_TABLE = preset_table("plastic-6mm").read_bytes()


@pytest.mark.slow(reason="fuzzes generated tables")
@FUZZ
@given(ops=_ops, bom=st.booleans())
def test_byte_mutations_of_a_granular_table(ops, bom):
    table = _mutate(_TABLE, ops)
    _simulate_bytes(json.dumps(GOOD).encode(), medium_table=(b"\xef\xbb\xbf" if bom else b"") + table)


# Any Python value given to a validated field: a result, or one short InputError line
_any_value = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(10**300, 10**1000), st.floats(),
    st.text(max_size=2000), st.binary(max_size=50), st.complex_numbers(), st.fractions(),
    st.lists(st.floats(), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.sampled_from([object(), float, (), frozenset({1}), "pitch-yaw", "yaw", 1e-320]),
)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(field=st.sampled_from(["n_joints", "link_length_m", "theta_max", "link_mass_kg", "layout",
                              "cycles", "rate_hz"]), value=_any_value)
def test_any_value_in_a_validated_field_is_one_short_line(field, value):
    from omegaturn import Robot
    from omegaturn.export import CommandSettings

    make = Robot if field in ("n_joints", "link_length_m", "theta_max", "link_mass_kg") else CommandSettings
    try:
        make(**{field: value})
    except ValueError as e:  # InputError is a ValueError
        msg = str(e)
        assert "\n" not in msg and len(msg) <= 160, msg
        assert msg.split(":")[0] in {"joints", "link_length_m", "theta_max_deg", "link_mass_kg",
                                     "link_width_m", "layout", "cycles", "rate_hz"}, msg


#: Values at the edges of the floats: the random draws above rarely put one on the field where it
#: breaks (a 1e-320 kg link mass passed the (0, 1000] check and overflowed in the solver's
#: rescaling, review 2026-12-25), so every numeric key of a gait file gets each of them.
EDGE_VALUES = ["5e-324", "1e-320", "2.2250738585072014e-308", "1e-306", "1e-300", "1e-200", "-1e-320",
               "1e308", "1.7976931348623157e308", "-1e308", "1e-12", "1e12"]
NUMERIC_KEYS = [k for k, v in GOOD.items() if isinstance(v, float)] + ["link_length_m", "link_width_m",
                                                                      "theta_max_deg", "link_mass_kg"]


@pytest.mark.slow(reason="fuzzes every numeric key of a gait file with the floats' edge values")
@pytest.mark.parametrize("key", NUMERIC_KEYS)
def test_every_numeric_key_at_the_edges_of_the_floats(key):
    """Each numeric key of a gait file with each edge value: one line and exit 2, or a converged
    number (0), or not converged (3): never a traceback, a NumPy warning or a second line."""
    import warnings
    for value in EDGE_VALUES:
        body = ", ".join(f"{json.dumps(k)}: {json.dumps(v)}" for k, v in GOOD.items() if k != key)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # a numpy overflow printed lines of its own
            _simulate_bytes(("{" + body + f", {json.dumps(key)}: {value}" + "}").encode())


@pytest.mark.slow(reason="fuzzes granular tables scaled to the floats' edges")
@pytest.mark.parametrize("columns", [(1,), (2,), (1, 2)])
def test_granular_columns_scaled_to_the_edges_of_the_floats(columns):
    """The preset table with force columns multiplied by each scale: one line and exit 2 (a column
    whose largest value is below 1e-306) or a number; both columns at 1e-320 overflowed in the
    solver's rescaling (review 2026-12-25)."""
    lines = _TABLE.decode("utf-8").splitlines()
    head = next(i for i, ln in enumerate(lines) if ln and not ln.startswith("#"))
    good = json.dumps(GOOD).encode()
    for scale in (1e-330, 1e-318, 1e-307, 1e-300, 1e-150, 1e150, 1e99):
        rows = []
        for ln in lines[head + 1:]:
            cells = ln.split(",")
            if len(cells) > max(columns) and not ln.startswith("#"):
                for c in columns:
                    cells[c] = repr(float(cells[c]) * scale)
            rows.append(",".join(cells))
        _simulate_bytes(good, medium_table="\n".join(lines[:head + 1] + rows).encode())
