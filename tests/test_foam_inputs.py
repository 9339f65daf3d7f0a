"""OpenFOAM cases that do not hold together, read by the tracker and the cloud export: each is refused in
one line naming the file, with nothing written (they were read on silently, booked impacts on the wrong
patch, tracked with velocities read past the end of an array, or ended in a traceback). The case is a
one-cell mesh written here (coupling.openfoam.box_mesh_files), so no OpenFOAM is needed."""
import os
import re

import numpy as np
import pytest

from agglo.cli import main
from agglo.errors import InputError
from coupling.openfoam import box_mesh_files, check_case

PM = os.path.join("constant", "polyMesh")


def _case(tmp_path):
    case = str(tmp_path / "case")
    box_mesh_files(case, (0, 0, 0), (1e-3, 1e-3, 1e-3))
    os.makedirs(os.path.join(case, "0"))
    with open(os.path.join(case, "0", "U"), "w") as fh:
        fh.write("FoamFile { class volVectorField; object U; }\ninternalField uniform (0.1 0 0);\n")
    p = str(tmp_path / "p.npz")
    np.savez(p, x=[[5e-4, 5e-4, 5e-4]], v=[[0.0, 0.0, 0.0]], d=[5e-6])
    return case, p


def _edit(case, rel, old, new, count=1):
    path = os.path.join(case, rel)
    text = open(path).read()
    assert old in text, (rel, old)
    with open(path, "w") as fh:
        fh.write(text.replace(old, new, count))


def _track(case, p, out, *extra):
    return main(["track", case, "--particles", p, "--time-end", "1e-4", "--out", out, *extra])


def test_a_sound_one_cell_case_tracks(tmp_path, capsys):
    case, p = _case(tmp_path)
    assert _track(case, p, str(tmp_path / "out")) == 0
    assert os.path.isdir(tmp_path / "out")


DAMAGES = [
    # (file, old, new, words of the refusal)
    ("0/U", "uniform (0.1 0 0)", "uniform (0.1 0)", "has 2 components"),
    ("0/U", "uniform (0.1 0 0)", "uniform (nan 0 0)", "NaN or inf"),
    ("0/U", "uniform (0.1 0 0)", "nonuniform List<vector> 2((0.1 0 0) (0 0 0))", "values for 1 cells"),
    ("0/U", "uniform (0.1 0 0)", "nonuniform List<vector> 1((0.1 0 0 0))", "has 4 components"),
    (f"{PM}/boundary", "type            wall;", "type            cyclic;", "type cyclic"),
    (f"{PM}/boundary", "nFaces          6;", "nFaces          5;", "the patches end at face 5"),
    (f"{PM}/boundary", "nFaces          6;", "", "needs whole nFaces and startFace"),
    (f"{PM}/boundary", "startFace       0;", "startFace       1;", "expected startFace 0"),
    (f"{PM}/owner", "6\n(\n0\n", "5\n(\n", "5 entries for 6 faces"),
    (f"{PM}/faces", "4(0 4 7 3)", "4(0 4 7 99)", "face 0 [0, 4, 7, 99] needs at least 3 points numbered 0 .. 7"),
    (f"{PM}/faces", "4(0 4 7 3)", "2(0 4)", "needs at least 3 points"),
    (f"{PM}/points", "(0 0 0)", "(nan 0 0)", "three finite coordinates"),
]


@pytest.mark.parametrize("rel,old,new,words", DAMAGES, ids=[f"{d[0]}:{d[3]}" for d in DAMAGES])
def test_a_case_that_does_not_hold_together_is_refused_in_one_line(tmp_path, capsys, rel, old, new, words):
    case, p = _case(tmp_path)
    _edit(case, rel, old, new)
    out = str(tmp_path / "out")
    # (--dt given: with a NaN velocity the automatic step was refused as "--dt = nan")
    assert _track(case, p, out, "--dt", "1e-5") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not os.path.exists(out)
    if rel.startswith(PM) and "cyclic" not in words:     # the cloud export reads the same mesh
        with pytest.raises(InputError, match=re.escape(words)):
            check_case(case)


def test_zero_cell_and_compressed_meshes_are_named(tmp_path, capsys):
    case, p = _case(tmp_path)
    for f in ("points", "faces", "owner"):
        path = os.path.join(case, PM, f)
        text = open(path).read()
        with open(path, "w") as fh:
            fh.write(text[:text.index("//")] + "0\n(\n)\n")
    _edit(case, f"{PM}/boundary", "nFaces          6;", "nFaces          0;")
    assert _track(case, p, str(tmp_path / "out")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no points" in err[0], err
    case2, _ = _case(tmp_path / "b")
    os.rename(os.path.join(case2, PM, "points"), os.path.join(case2, PM, "points.gz"))
    assert _track(case2, p, str(tmp_path / "out")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "points.gz is compressed" in err[0], err


def test_a_refused_cloud_leaves_no_output_folder(tmp_path, capsys):
    """The case holds a cloud of the user's under the tracker's cloud name at the end time: refused (it was),
    and now before --out is made (a new folder holding a lock was left, while the message said nothing was
    written)."""
    case, p = _case(tmp_path)
    mine = os.path.join(case, "0.0001", "lagrangian", "aggloTracked")
    os.makedirs(mine)
    with open(os.path.join(mine, "positions"), "w") as fh:
        fh.write("mine\n")
    out = str(tmp_path / "out")
    assert _track(case, p, out) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was not written by agglo" in err[0], err
    assert not os.path.exists(out) and open(os.path.join(mine, "positions")).read() == "mine\n"
