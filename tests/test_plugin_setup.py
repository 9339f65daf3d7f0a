"""openfoam-plugin without OpenFOAM running: the deb-src entry is derived from the machine's own package
sources (a fake apt folder here; the tests never touch the system's), and configure keeps the modes of
the case files it edits and says, one line each, what it leaves aside."""
import os
import re
import stat

import numpy as np
import pytest

from agglo.cli import main
from agglo.errors import InputError
from coupling import cases, plugin
from coupling.openfoam import box_mesh_files


def test_deb_src_twin_of_a_deb822_entry(tmp_path):
    (tmp_path / "sources.list.d").mkdir()
    (tmp_path / "sources.list.d" / "a.sources").write_text(
        "Types: deb\nURIs: http://example.invalid/other\nSuites: x\nComponents: main\n\n")
    (tmp_path / "sources.list.d" / "debian.sources").write_text(
        "Types: deb\n# a comment\nURIs: http://mirror.invalid/debian\nSuites: bookworm bookworm-updates\n"
        "Components: main\nSigned-By: /usr/share/keyrings/k.gpg\n\n"
        "Types: deb\nURIs: http://mirror.invalid/debian-security\nSuites: bookworm-security\nComponents: main\n")
    name, text = plugin.deb_src_entry("http://mirror.invalid/debian", str(tmp_path))
    assert name == "agglo-deb-src.sources"
    assert text == ("Types: deb-src\nURIs: http://mirror.invalid/debian\nSuites: bookworm bookworm-updates\n"
                    "Components: main\nSigned-By: /usr/share/keyrings/k.gpg\n")


def test_deb_src_twin_of_a_one_line_entry(tmp_path):
    (tmp_path / "sources.list").write_text("# deb http://mirror.invalid/debian old main\n"
                                           "deb [arch=amd64] http://mirror.invalid/debian/ bookworm main contrib\n")
    assert plugin.deb_src_entry("http://mirror.invalid/debian", str(tmp_path)) == (
        "agglo-deb-src.list", "deb-src [arch=amd64] http://mirror.invalid/debian/ bookworm main contrib\n")
    with pytest.raises(InputError, match="no deb entry for http://nowhere.invalid"):
        plugin.deb_src_entry("http://nowhere.invalid", str(tmp_path))


def _case(tmp_path, monkeypatch, **kw):
    """impact_box's case with a hand-written one-cell mesh instead of blockMesh's (no OpenFOAM needed)."""
    case = str(tmp_path / "case")
    box_mesh_files(case, (0, 0, 0), (1e-2, 1e-2, 1e-2))
    monkeypatch.setattr(cases, "run_foam", lambda cmd, case, log=None: "")
    cases.impact_box(case, (0, 0, 0), (1e-2, 1e-2, 1e-2), (1, 1, 1), **kw)
    return case


def _notes(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert all(ln.startswith("agglo: note: ") for ln in err), err
    return err


def test_configure_keeps_the_modes_of_the_case_files(tmp_path, monkeypatch, capsys):
    case = _case(tmp_path, monkeypatch)
    props = os.path.join(case, "constant", "kinematicCloudProperties")
    ctl = os.path.join(case, "system", "controlDict")
    os.chmod(props, 0o644)
    os.chmod(ctl, 0o640)
    old = os.umask(0o077)
    try:
        assert main(["openfoam-plugin", "configure", case, "--lib", "/x/libaggloCriterion.so"]) == 0
    finally:
        os.umask(old)
    assert "aggloCriterion" in open(props).read() and "/x/libaggloCriterion.so" in open(ctl).read()
    assert stat.S_IMODE(os.stat(props).st_mode) == 0o644
    assert stat.S_IMODE(os.stat(ctl).st_mode) == 0o640
    assert _notes(capsys) == []         # impact_box's case: nothing left aside


def test_configure_says_what_it_leaves_aside(tmp_path, monkeypatch, capsys):
    x = np.array([[5e-3, 5e-3, 5e-3]])
    case = _case(tmp_path, monkeypatch, particles=dict(x=x, d=np.array([6e-3]), U=np.zeros((1, 3))))
    props = os.path.join(case, "constant", "kinematicCloudProperties")
    text = open(props).read()
    text = text.replace("youngsModulus   10000000000", "youngsModulus   5e10")
    text = text.replace("collisionModel  none;", "collisionModel  pairCollision;\n    pairCollisionCoeffs\n    {\n"
                        "        wallModel wallLocalSpringSliderDashpot;\n    }")
    assert "youngsModulus   5e10" in text and "pairCollision" in text
    open(props, "w").write(text)
    assert main(["openfoam-plugin", "configure", case, "--lib", "/x.so"]) == 0
    notes = _notes(capsys)
    assert len(notes) == 3, notes
    assert re.search(r"youngsModulus 5e10 .* not used by the criterion, which uses E = 1e\+10 Pa", notes[0])
    assert re.search(r"parcel diameters 0.006 \.\. 0.006 m \(0/lagrangian/demInput/d\) reach far outside", notes[1])
    assert re.search(r"collisionModel pairCollision \(wallModel wallLocalSpringSliderDashpot\) .* never fires",
                     notes[2])
    # the user's choice of E silences the first; a sizeDistribution is read as well
    text = open(props).read().replace("injectedParticleInjection;", "injectedParticleInjection;\n"
                                      "            sizeDistribution { type fixedValue; fixedValueDistribution "
                                      "{ value 1e-8; } }")
    open(props, "w").write(text)
    assert main(["openfoam-plugin", "configure", case, "--lib", "/x.so", "--E", "5e10"]) == 0
    notes = _notes(capsys)
    assert len(notes) == 2 and "youngsModulus" not in notes[0]
    assert "parcel diameters 1e-08 .. 0.006 m (0/lagrangian/demInput/d and sizeDistribution)" in notes[0]


def test_configure_refusal_writes_nothing(tmp_path, monkeypatch, capsys):
    case = _case(tmp_path, monkeypatch)
    props = os.path.join(case, "constant", "kinematicCloudProperties")
    text = open(props).read().replace("patchInteractionModel standardWallInteraction;", "")
    open(props, "w").write(text)
    assert main(["openfoam-plugin", "configure", case, "--lib", "/x.so"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no 'patchInteractionModel' entry" in err[0]
    assert open(props).read() == text


def test_configure_names_fibre_patches(tmp_path, monkeypatch, capsys):
    """--fibre-radius PATCH=RC writes fibreRadius into that patch's entry (read by the plugin's
    AggloCriterion.C); a patch that is not a wall, or a bad radius, is one line and nothing is written."""
    from coupling.plugin import patches
    case = _case(tmp_path, monkeypatch)
    props = os.path.join(case, "constant", "kinematicCloudProperties")
    wall = [n for n, t in patches(case) if t == "wall"][0]
    before = open(props).read()
    for bad, needle in (("nowall=5e-6", "not a wall patch"), (f"{wall}=-1", "outside the allowed range [1e-09, 0.01] m"),
                        (f"{wall}", "PATCH=RC")):
        assert main(["openfoam-plugin", "configure", case, "--lib", "/x.so", "--fibre-radius", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err
        assert open(props).read() == before
    assert main(["openfoam-plugin", "configure", case, "--lib", "/x.so", "--fibre-radius", f"{wall}=5e-6"]) == 0
    text = open(props).read()
    block = text[text.index(f"{wall}", text.index("patches")):]
    m = re.search(r"fibreRadius\s+([0-9.e+-]+)\s*;", block[:block.index("}")])
    assert m and float(m.group(1)) == pytest.approx(5e-6, rel=1e-12), block[:400]
