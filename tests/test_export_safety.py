"""agglo export openfoam never deletes or overwrites what it did not write, and refuses bad names and
values before the first file (one line, exit 2). Runs without OpenFOAM: the run is a small synthetic
timeseries.h5 and the "existing case" a one-cell mesh read by pyvista."""
import os
import re

import numpy as np
import pytest

from agglo.cli import main
from agglo.output import write_h5
from conftest import require_module


def _run(tmp_path, frames=None, name="run"):
    run = tmp_path / name
    run.mkdir()
    rng = np.random.default_rng(1)
    if frames is None:
        frames = [dict(time=t, step=k, x=rng.uniform(0, 1e-4, (5, 3)), v=rng.normal(0, 1e-2, (5, 3)),
                       r=np.full(5, 1e-6)) for k, t in enumerate((0.0, 1e-3))]
    write_h5(run / "timeseries.h5", {f"frame_{k:05d}": dict(fr, _attrs=dict(time=fr["time"], step=fr["step"]))
                                     for k, fr in enumerate(frames)})
    (run / "summary.json").write_text("{}")
    return run


def _tree(folder):
    return {os.path.relpath(os.path.join(r, f), folder): open(os.path.join(r, f), "rb").read()
            for r, _, fs in os.walk(folder) for f in fs}


def _refused(argv, capsys, pattern):
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("agglo: error:"), err
    assert re.search(pattern, err[0]), err[0]


def _fake_case(case):
    for f, text in {"0/U": "internalField uniform (0 0 0);\n", "system/controlDict": "application DPMFoam;\n",
                    "constant/kinematicCloudProperties": "subModels {}\n"}.items():
        os.makedirs(case / os.path.dirname(f), exist_ok=True)
        (case / f).write_text(text)


def test_view_into_an_openfoam_case_is_refused_and_its_files_survive(tmp_path, capsys):
    run = _run(tmp_path)
    case = tmp_path / "case"
    _fake_case(case)
    before = _tree(case)
    _refused(["export", "openfoam", run, "--case", case, "--cloud", "demCloud", "--view"], capsys, "not empty")
    assert _tree(case) == before


def test_view_into_the_run_itself_is_refused(tmp_path, capsys):
    run = _run(tmp_path)
    before = _tree(run)
    _refused(["export", "openfoam", run, "--case", run, "--cloud", "demCloud", "--view"], capsys, "not empty")
    assert _tree(run) == before


def test_view_into_the_current_folder_is_refused(tmp_path, capsys, monkeypatch):
    run = _run(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("mine")
    monkeypatch.chdir(work)
    _refused(["export", "openfoam", run, "--case", ".", "--cloud", "demCloud", "--view"], capsys, "not empty")
    assert _tree(work) == {"notes.txt": b"mine"}


def test_view_case_new_empty_and_rewritten_but_never_someone_elses(tmp_path, capsys):
    run = _run(tmp_path)
    for case in (tmp_path / "new", tmp_path / "empty"):
        if case.name == "empty":
            case.mkdir()
        assert main(["export", "openfoam", str(run), "--case", str(case), "--cloud", "demCloud", "--view"]) == 0
        files = _tree(case)
        assert "case.foam" in files and "0.001/lagrangian/demCloud/positions" in files
    capsys.readouterr()
    # a second export into a case this command wrote replaces its own files (no stale cloud left) ...
    case = tmp_path / "new"
    assert main(["export", "openfoam", str(run), "--case", str(case), "--cloud", "other", "--view"]) == 0
    files = _tree(case)
    assert "0.001/lagrangian/other/positions" in files
    assert not any("demCloud" in f for f in files)
    assert not any(".agglo-stage-" in f for f in files)
    # a staging folder left by a killed export is cleared; a user's folder of that name is not agglo's
    os.makedirs(case / ".agglo-stage-killed" / "0")
    (case / ".agglo-stage-killed" / ".agglo-stage").write_text("")
    assert main(["export", "openfoam", str(run), "--case", str(case), "--cloud", "other", "--view"]) == 0
    assert not (case / ".agglo-stage-killed").exists()
    empty = tmp_path / "mine"
    (empty / ".agglo-stage-mine").mkdir(parents=True)
    _refused(["export", "openfoam", run, "--case", empty, "--cloud", "demCloud", "--view"], capsys, "not empty")
    assert (empty / ".agglo-stage-mine").is_dir()
    # ... but once the user put a file into it, it is refused and the file survives
    (case / "constant" / "myNotes").write_text("keep")
    before = _tree(case)
    _refused(["export", "openfoam", run, "--case", case, "--cloud", "demCloud", "--view"], capsys,
             r"constant/myNotes was not written by agglo")
    assert _tree(case) == before


def test_view_case_files_follow_the_umask(tmp_path):
    run = _run(tmp_path)
    old = os.umask(0o022)
    try:
        assert main(["export", "openfoam", str(run), "--case", str(tmp_path / "v"), "--cloud", "c", "--view"]) == 0
    finally:
        os.umask(old)
    assert os.stat(tmp_path / "v" / "0.001" / "lagrangian" / "c" / "positions").st_mode & 0o777 == 0o644
    assert os.stat(tmp_path / "v" / "0.001" / "lagrangian" / "c").st_mode & 0o777 == 0o755


@pytest.mark.parametrize("flag, name, pattern", [
    ("--cloud", "dem Cloud", "give one word"), ("--cloud", "a;b", "give one word"),
    ("--cloud", "{x}", "give one word"), ("--cloud", "../x", "give one word"), ("--cloud", "a/b", "give one word"),
    ("--cloud", "..", "give one word"), ("--injection", "../x", "give one word"),
    ("--injection", "in put", "give one word"), ("--injection", "demCloud", "its own name, not the cloud's")])
def test_bad_cloud_and_injection_names(tmp_path, capsys, flag, name, pattern):
    run = _run(tmp_path)
    argv = ["export", "openfoam", run, "--case", tmp_path / "v", "--view", "--cloud", "demCloud", flag, name]
    _refused(argv, capsys, pattern)
    assert not (tmp_path / "v").exists() and not (tmp_path / "x").exists()


def test_injection_may_not_take_an_existing_cloud_of_the_case(tmp_path, capsys):
    run = _run(tmp_path)
    case = tmp_path / "case"
    _fake_case(case)
    os.makedirs(case / "0.001" / "lagrangian" / "demCloud")
    (case / "0.001" / "lagrangian" / "demCloud" / "positions").write_text("0\n(\n)\n")
    before = _tree(case)
    _refused(["export", "openfoam", run, "--case", case, "--cloud", "c2", "--injection", "kinematicCloud"], capsys,
             "solver's cloud")
    _refused(["export", "openfoam", run, "--case", case, "--cloud", "c2", "--injection", "demCloud"], capsys,
             r"0.001/lagrangian/demCloud is another cloud")
    assert _tree(case) == before


@pytest.mark.parametrize("key, value, pattern", [
    ("x", np.nan, r"particle 3 \(origId 3\) has x = .*nan.*not finite"),
    ("x", np.inf, r"particle 3 .* has x = .*inf"), ("v", -np.inf, r"particle 3 .* has v"),
    ("r", 0.0, r"particle 3 .* has r = 0.0, not > 0")])
def test_non_finite_particles_are_refused_with_their_index(tmp_path, capsys, key, value, pattern):
    rng = np.random.default_rng(2)
    fr = dict(time=0.0, step=0, x=rng.uniform(0, 1e-4, (6, 3)), v=np.zeros((6, 3)), r=np.full(6, 1e-6))
    fr[key] = fr[key].copy()
    fr[key][3] = value
    run = _run(tmp_path, [fr])
    _refused(["export", "openfoam", run, "--case", tmp_path / "v", "--cloud", "demCloud", "--view"], capsys,
             r"frame 0 \(time 0 s\): " + pattern)
    assert not (tmp_path / "v").exists()


def test_two_frames_with_one_time_are_refused(tmp_path, capsys):
    fr = dict(step=0, x=np.zeros((1, 3)), v=np.zeros((1, 3)), r=np.full(1, 1e-6))
    run = _run(tmp_path, [dict(fr, time=1e-3), dict(fr, time=2e-3, step=1), dict(fr, time=2e-3 + 1e-15, step=2)])
    _refused(["export", "openfoam", run, "--case", tmp_path / "v", "--cloud", "demCloud", "--view"], capsys,
             r"frames 1 and 2 both fall in time folder 0.002")
    assert not (tmp_path / "v").exists()


def test_existing_case_keeps_what_agglo_did_not_write(tmp_path, capsys):
    require_module("pyvista", "pip install pyvista")
    from coupling.openfoam import box_mesh_files
    run = _run(tmp_path)
    case = tmp_path / "case"
    box_mesh_files(str(case), (-1e-4, -1e-4, -1e-4), (2e-4, 2e-4, 2e-4))
    # the solver's own output cloud at a frame's time: not ours, refused, untouched
    solver = case / "0.001" / "lagrangian" / "demCloud"
    solver.mkdir(parents=True)
    (solver / "positions").write_text("FoamFile { class Cloud<basicKinematicParcel>; }\n0\n(\n)\n")
    before = _tree(case)
    _refused(["export", "openfoam", run, "--case", case, "--cloud", "demCloud"], capsys,
             r"0.001/lagrangian/demCloud/positions in .* was not written by agglo")
    assert _tree(case) == before
    # another name is fine, twice (its own folders are replaced), with an injection input beside it
    for _ in range(2):
        assert main(["export", "openfoam", str(run), "--case", str(case), "--cloud", "aggloCloud",
                     "--injection", "aggloInput"]) == 0
    files = _tree(case)
    assert files["0.001/lagrangian/demCloud/positions"] == before["0.001/lagrangian/demCloud/positions"]
    assert "0/lagrangian/aggloInput/positions" in files and "0.001/lagrangian/aggloCloud/positions" in files
    assert b"Cloud<injectedParticle>" in files["0/lagrangian/aggloInput/positions"]


PLATE = os.path.join(os.path.dirname(__file__), os.pardir, "examples", "plate_deposition.toml")


@pytest.mark.parametrize("name", ["in.agglo", "scene.data", "agglo_export.json"])
def test_lammps_export_never_overwrites_a_users_file(tmp_path, capsys, name):
    """agglo export lammps into a folder holding the user's own in.agglo (or data / json file of a name it
    writes): one line, exit 2, the folder untouched; its own earlier export is rewritten."""
    out = tmp_path / "deck"
    out.mkdir()
    (out / name).write_text("# my own deck\n")
    (out / "notes.txt").write_text("mine")
    before = _tree(out)
    argv = ["export", "lammps", PLATE, "--out", out, "--lammps-version", "2025"]
    _refused(argv, capsys, rf"{re.escape(name)} there was not written by agglo export lammps")
    assert _tree(out) == before
    (out / name).unlink()
    assert main([str(a) for a in argv]) == 0            # the user's other files are left as they are
    assert main([str(a) for a in argv]) == 0            # and its own files are its to rewrite
    files = _tree(out)
    assert files["notes.txt"] == b"mine" and files["in.agglo"].startswith(b"# in.agglo -- written by")
    os.chmod(out / "in.agglo", 0o644)
    (out / "in.agglo").unlink()
    (out / "in.agglo").mkdir()
    _refused(argv, capsys, r"in.agglo there was not written")


def test_view_case_holding_a_link_is_refused_and_what_the_link_reaches_survives(tmp_path, capsys):
    """A view case whose system folder (or a listed file) was replaced by a link to the user's own files: the
    rewrite removed the old view's files through the link (a user's controlDict, fvSchemes and fvSolution
    outside the case were deleted) and ended in a traceback. Refused in one line, nothing touched."""
    run = _run(tmp_path)
    case = tmp_path / "v"
    assert main(["export", "openfoam", str(run), "--case", str(case), "--cloud", "demCloud", "--view"]) == 0
    capsys.readouterr()
    user = tmp_path / "project" / "system"
    user.mkdir(parents=True)
    for f in ("controlDict", "fvSchemes", "fvSolution", "notes.txt"):
        (user / f).write_text(f"mine {f}")
    for linked in ("system", "system/controlDict"):
        os.system(f"rm -rf {case}/system")
        if linked == "system":
            os.symlink(user, case / "system")
        else:
            (case / "system").mkdir()
            for f in ("fvSchemes", "fvSolution"):
                (case / "system" / f).write_text("")
            os.symlink(user / "controlDict", case / "system" / "controlDict")
        before = _tree(user)
        _refused(["export", "openfoam", run, "--case", case, "--cloud", "demCloud", "--view"], capsys,
                 f"{linked} is a link, which agglo export did not write")
        assert _tree(user) == before and len(before) == 4


def test_a_run_whose_first_frame_has_no_particle_is_exported(tmp_path, capsys):
    """A run fed by a source has no particle in its first frame: the export ended in a numpy traceback."""
    rng = np.random.default_rng(2)
    frames = [dict(time=0.0, step=0, x=np.zeros((0, 3)), v=np.zeros((0, 3)), r=np.zeros(0)),
              dict(time=1e-3, step=1, x=rng.uniform(0, 1e-4, (3, 3)), v=np.zeros((3, 3)), r=np.full(3, 1e-6))]
    run = _run(tmp_path, frames)
    case = tmp_path / "v"
    assert main(["export", "openfoam", str(run), "--case", str(case), "--cloud", "demCloud", "--view"]) == 0
    assert open(case / "0" / "lagrangian" / "demCloud" / "positions").read().split("\n")[-4:] == ["0", "(", ")", ""]
