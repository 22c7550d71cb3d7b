"""The compiled kernels' cache cannot lie about the code (numba checks only the file of the function
it compiled, while a kernel carries the kernels it calls from other files compiled into it)."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from omegaturn import _compiled

ROOT = Path(_compiled.__file__).resolve().parent


def test_every_kernel_module_is_listed():
    """A module with a compiled kernel missing from KERNEL_MODULES would leave its sources out of
    the cache's name."""
    found = set()
    for f in ROOT.rglob("*.py"):
        if re.search(r"^@(_?njit|_kernel_common\.njit)\b", f.read_text(), re.M) or f.name == "_compiled.py":
            found.add(f.relative_to(ROOT).with_suffix("").as_posix())
    assert found == set(_compiled.KERNEL_MODULES)


def _copy_sources(tmp_path) -> Path:
    root = tmp_path / "src" / "omegaturn"
    shutil.copytree(ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    return root


def test_the_cache_name_follows_every_source_a_kernel_is_built_from(tmp_path):
    root = _copy_sources(tmp_path)
    base = _compiled._digest(root)
    sources = _compiled.kernel_sources(root)
    # the kernel modules, what they import (constants: KAPPA from _coulomb_links into _fwd), the
    # package modules those import (settings of the solver), and nothing of the studies or the CLI
    assert {"_compiled.py", "quasistatic/_coulomb_links.py", "quasistatic/settings.py"} <= set(sources)
    assert not any(p.startswith(("studies/", "commands/", "cli", "report")) for p in sources)
    for rel_path, changed in (("_compiled.py", True), ("quasistatic/settings.py", True),
                              ("studies/reproduce.py", False), ("cli.py", False)):
        f = root / rel_path
        text = f.read_text()
        f.write_text(text + "\n# an edit\n")
        assert (_compiled._digest(root) != base) is changed, rel_path
        f.write_text(text)
    assert _compiled._digest(root) == base


@pytest.mark.slow(reason="compiles the kernels again in subprocesses")
def test_an_edited_helper_in_another_file_is_compiled_again(tmp_path):
    """``_coulomb_links._rel`` calls ``_compiled.rel`` (another file). With numba's own cache
    beside each file, the edit of ``rel`` below was not seen: the old machine code stayed in use
    (5.0 after the edit, and a solver whose residual cannot converge reported converged)."""
    pytest.importorskip("numba")
    root = _copy_sources(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(root.parent))
    env.pop("NUMBA_CACHE_DIR", None)
    code = ("import numpy as np\nfrom omegaturn.quasistatic._coulomb_links import _rel\n"
            "print(_rel(np.array([0, 3.0, 4.0, 0, 0, 0, 0, 0, 0, 0, 1.0]), 1.0))\n")

    def run() -> str:
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        return out.stdout.strip()

    assert run() == "5.0"  # |(3, 4, 0)| / 1
    folders = list((root / "__pycache__").glob("kernels-*"))
    assert len(folders) == 1 and list(folders[0].rglob("*.nbi"))  # cached there
    assert run() == "5.0"  # from the cache
    f = root / "_compiled.py"
    text = f.read_text()
    assert text.count("return math.sqrt(g0 * g0") == 1
    f.write_text(text.replace("return math.sqrt(g0 * g0", "return 2.0 * math.sqrt(g0 * g0"))
    assert run() == "10.0"
    assert len(list((root / "__pycache__").glob("kernels-*"))) == 2  # the old folder is kept a while


def test_every_import_form_is_followed(tmp_path, monkeypatch):
    """``from . import a as b``, a parenthesized list over lines, absolute ``from omegaturn.x``
    and ``import omegaturn.x``: each names a module whose globals a kernel may compile in."""
    root = tmp_path / "omegaturn"
    (root / "sub").mkdir(parents=True)
    for name in ("a", "b", "c", "e", "f", "sub/__init__", "sub/d"):
        (root / f"{name}.py").write_text("")
    (root / "_compiled.py").write_text("from . import a as aa\nfrom .b import (\n    x,\n    y as z)\n"
                                       "import omegaturn.c\nfrom omegaturn.sub import d\nfrom omegaturn import e\n")
    monkeypatch.setattr(_compiled, "KERNEL_MODULES", ("_compiled",))
    assert sorted(_compiled.kernel_sources(root)) == ["_compiled.py", "a.py", "b.py", "c.py", "e.py",
                                                      "sub/__init__.py", "sub/d.py"]  # not f.py
