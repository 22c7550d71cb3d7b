"""savefig_tight: the PNG matplotlib writes with bbox_inches="tight", byte for byte, drawn once."""

import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from omegaturn.plots import savefig_tight  # noqa: E402


def _pyplot_figure():
    fig, (a, b) = plt.subplots(1, 2, figsize=(6, 3))
    x = np.linspace(0, 6, 50)
    a.plot(x, np.sin(x), label="sin")
    a.plot(x, np.cos(x), label="cos")
    a.set_xlabel("phase (rad)")
    a.set_title("a long title that reaches past the axes on the left side")
    b.imshow(np.arange(12.0).reshape(3, 4))
    b.legend(*a.get_legend_handles_labels(), loc="upper left", bbox_to_anchor=(1.02, 1.0))  # outside
    b.annotate("note far out", (3, 2), xytext=(5.5, -0.5), arrowprops={"arrowstyle": "->"})
    fig.tight_layout()
    return fig


def _plain_figure():
    fig = Figure(figsize=(4, 3))
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [2, 0, 1], "o-", label="points")
    ax.legend()  # loc="best": placed at draw time
    ax.set_ylabel("turning per cycle (deg)")
    fig.suptitle("a figure made without pyplot")
    return fig


def _draws(fig, fn):
    calls = []
    orig = fig.draw
    fig.draw = lambda renderer: (calls.append(1), orig(renderer))[1]
    fn()
    return len(calls)


@pytest.mark.parametrize("make", [_pyplot_figure, _plain_figure])
@pytest.mark.parametrize("dpi", [72, 130])
def test_the_same_png_as_matplotlib_tight_and_one_draw(make, dpi):
    ref, mine = io.BytesIO(), io.BytesIO()
    fig = make()
    n_ref = _draws(fig, lambda: fig.savefig(ref, format="png", dpi=dpi, bbox_inches="tight"))
    fig2 = make()
    n_mine = _draws(fig2, lambda: savefig_tight(fig2, mine, fmt="png", dpi=dpi))
    assert mine.getvalue() == ref.getvalue()
    assert (n_ref, n_mine) == (2, 1)
    plt.close("all")


def test_layout_engines_and_other_formats_are_saved_as_matplotlib_does():
    """A constrained layout is laid out at draw time, so the box cannot be known before: the
    figure goes through matplotlib's two-pass "tight" save (and so does any vector format)."""
    fig = plt.figure(layout="constrained", figsize=(4, 3))
    fig.add_subplot().set_title("constrained")
    ref, mine = io.BytesIO(), io.BytesIO()
    fig.savefig(ref, format="png", dpi=90, bbox_inches="tight")
    assert _draws(fig, lambda: savefig_tight(fig, mine, fmt="png", dpi=90)) == 2
    assert mine.getvalue() == ref.getvalue()
    pdf = io.BytesIO()
    savefig_tight(_plain_figure(), pdf, fmt="pdf", dpi=90)
    assert pdf.getvalue().startswith(b"%PDF")
    plt.close("all")
