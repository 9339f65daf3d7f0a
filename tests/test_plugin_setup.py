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


def _lib(tmp_path):
    """A file standing in for the built library (configure checks that --lib exists)."""
    lib = tmp_path / "lib" / plugin.LIB_NAME
    lib.parent.mkdir(exist_ok=True)
    lib.write_bytes(b"")
    return str(lib)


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
        assert main(["openfoam-plugin", "configure", case, "--lib", _lib(tmp_path)]) == 0
    finally:
        os.umask(old)
    assert "aggloCriterion" in open(props).read() and _lib(tmp_path) in open(ctl).read()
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
    assert main(["openfoam-plugin", "configure", case, "--lib", _lib(tmp_path)]) == 0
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
    assert main(["openfoam-plugin", "configure", case, "--lib", _lib(tmp_path), "--E", "5e10"]) == 0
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


def test_configure_edits_the_real_entries_and_keeps_the_users_libraries(tmp_path, monkeypatch, capsys):
    """The cloud's patchInteractionModel entry is found outside comments (with a comment after it on its
    line, or a commented-out entry above it, the entry was left as it was while configure said it was done,
    or the criterion was written into the comment); the case's own libraries stay in controlDict's libs
    (they were deleted) and a function object's libs is not touched; configuring again replaces the
    library's path, and a --lib that does not exist is refused with nothing written."""
    case = _case(tmp_path, monkeypatch)
    props = os.path.join(case, "constant", "kinematicCloudProperties")
    ctl = os.path.join(case, "system", "controlDict")
    text = open(props).read()
    entry = "patchInteractionModel standardWallInteraction;"
    assert text.count(entry) == 1
    text = text.replace(entry, "/* patchInteractionModel rebound;\n    patchInteractionModel none; */\n    "
                        + entry + " // bounce")
    open(props, "w").write(text)
    with open(ctl, "a") as fh:
        fh.write('libs ("libmyBCs.so" "libfieldFunctionObjects.so");\n'
                 'functions\n{\n    probes\n    {\n        libs ("libsampling.so");\n    }\n}\n')
    for rep in range(2):
        lib = str(tmp_path / f"build{rep}" / plugin.LIB_NAME)
        os.makedirs(os.path.dirname(lib))
        open(lib, "w").close()
        assert main(["openfoam-plugin", "configure", case, "--lib", lib]) == 0
        got = plugin.blank_comments(open(props).read())
        assert re.findall(r"patchInteractionModel\s+(\w+)\s*;", got) == ["aggloCriterion"], got
        assert got.count("aggloCriterionCoeffs") == 1
        assert "/* patchInteractionModel rebound;" in open(props).read()     # the user's comment is kept
        c = open(ctl).read()
        assert f'libs ("libmyBCs.so" "libfieldFunctionObjects.so" "{lib}");' in c, c
        assert 'libs ("libsampling.so");' in c and c.count(plugin.LIB_NAME) == 1, c
    capsys.readouterr()
    before = (open(props).read(), open(ctl).read())
    assert main(["openfoam-plugin", "configure", case, "--lib", str(tmp_path / "none.so")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.so: no such file" in err[0], err
    assert (open(props).read(), open(ctl).read()) == before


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
    assert main(["openfoam-plugin", "configure", case, "--lib", _lib(tmp_path), "--fibre-radius", f"{wall}=5e-6"]) == 0
    text = open(props).read()
    block = text[text.index(f"{wall}", text.index("patches")):]
    m = re.search(r"fibreRadius\s+([0-9.e+-]+)\s*;", block[:block.index("}")])
    assert m and float(m.group(1)) == pytest.approx(5e-6, rel=1e-12), block[:400]


def test_build_in_a_cache_path_with_white_space_is_one_line(tmp_path, monkeypatch, capsys):
    """OpenFOAM's wmake cannot build under a path with white space (the build ended in a shell error from
    its unquoted scripts): refused in one line, nothing made."""
    cache = tmp_path / "my cache"
    monkeypatch.setenv("AGGLO_CACHE_DIR", str(cache))
    assert main(["openfoam-plugin", "build"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "white space" in err[0] and "AGGLO_CACHE_DIR" in err[0], err
    assert not cache.exists()


def test_configure_writes_both_files_or_neither(tmp_path, monkeypatch, capsys):
    """system/ not writable (another owner): the cloud properties were rewritten for aggloCriterion, then the
    controlDict write ended in a traceback, leaving a case whose solver cannot load the model. Now one line,
    and both files as they were."""
    import tempfile
    case = _case(tmp_path, monkeypatch)
    files = [os.path.join(case, "constant", "kinematicCloudProperties"), os.path.join(case, "system", "controlDict")]
    before = [open(f).read() for f in files]
    real = tempfile.mkstemp

    def read_only_system(*a, **kw):
        if os.path.basename(kw.get("dir", "")) == "system":
            raise PermissionError(13, "Permission denied", kw["dir"])
        return real(*a, **kw)
    monkeypatch.setattr(tempfile, "mkstemp", read_only_system)
    assert main(["openfoam-plugin", "configure", case, "--lib", _lib(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Permission denied" in err[0] and "the case is unchanged" in err[0], err
    assert [open(f).read() for f in files] == before
    assert not [f for f in os.listdir(os.path.join(case, "constant")) if f.endswith(".part")]
