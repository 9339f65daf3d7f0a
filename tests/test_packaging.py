"""The package as a user installs it: the wheel holds everything the plugin build reads, and the suite
imports the installed packages, not the checkout's (asserted when AGGLO_TEST_INSTALLED=1)."""
import os
import shutil
import subprocess
import sys
import zipfile

import pytest

from conftest import CHECKOUT

HAVE_SOURCE = os.path.isfile(os.path.join(CHECKOUT, "pyproject.toml"))


@pytest.mark.skipif(os.environ.get("AGGLO_TEST_INSTALLED") != "1", reason="AGGLO_TEST_INSTALLED=1 not set")
def test_packages_are_imported_from_the_installation():
    import agglo
    import coupling
    import criteria
    from coupling import plugin
    for mod in (agglo, criteria, coupling, plugin):
        path = os.path.realpath(mod.__file__)
        assert not path.startswith(os.path.realpath(CHECKOUT) + os.sep), f"{mod.__name__} imported from {path}"
    # and so do the subprocesses the tests start from the checkout (python -m agglo ...)
    code = "import agglo, criteria, coupling; print(agglo.__file__, criteria.__file__, coupling.__file__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=CHECKOUT)
    for path in out.stdout.split():
        assert not os.path.realpath(path).startswith(os.path.realpath(CHECKOUT) + os.sep), path


@pytest.mark.skipif(not HAVE_SOURCE, reason="needs the source tree (pyproject.toml beside tests/)")
def test_wheel_holds_every_file_the_plugin_build_reads(tmp_path):
    from coupling.plugin import source_files
    src = tmp_path / "src"       # a copy, so building leaves no build/ or egg-info in the checkout
    shutil.copytree(CHECKOUT, src, ignore=shutil.ignore_patterns(".git", "build", "*.egg-info", "__pycache__",
                                                                  ".pytest_cache", "demo_out"))
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                        "-w", str(tmp_path / "dist"), str(src)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    wheel, = (tmp_path / "dist").glob("agglo-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    needed = source_files(os.path.join(CHECKOUT, "coupling", "openfoam_plugin"))
    assert {"Make/files", "Make/options", "AggloCriterion.C", "AggloCriterion.H"} <= set(needed)
    missing = [f for f in needed if f"coupling/openfoam_plugin/{f}" not in names]
    assert not missing, f"not in the wheel: {missing}"
    # and what the installed package's build reads is the same list
    assert source_files() == needed
    for data in ("criteria/data/coefficients.json", "agglo/scenes/", "agglo/templates/many.py",
                 "agglo/templates/contacts.py"):
        assert any(n.startswith(data) for n in names), data
