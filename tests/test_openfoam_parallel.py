"""The criterion plugin in a decomposed OpenFOAM case on 2 ranks gives the serial run's per-patch fates.

The channel case of tests/test_coupling.py (3000 particles, drag, four walls, open ends), run serially and
decomposed into 2 processors (``decomposePar``, ``mpirun -np 2 icoUncoupledKinematicParcelFoam -parallel``)
with each processor's particles written by ``agglo export openfoam RUN --case CASE --injection demInput`` from
an agglo run folder holding the same particles (coupling.foam_parallel). Tracking is deterministic and the
decision per impact is local, so the fate counts must be equal, not just statistically close.
"""
import os
import shutil
import subprocess

import numpy as np
import pytest

from agglo.cli import main

HAVE_FOAM = shutil.which("decomposePar") is not None and shutil.which("icoUncoupledKinematicParcelFoam") is not None


def foam_mpirun():
    """OpenFOAM's own mpirun (the Open MPI its Pstream is built on), beside the solver: not another MPI's
    mpirun that may stand first on PATH (the mpich wheel of the current LAMMPS brings one)."""
    return os.path.join(os.path.dirname(shutil.which("icoUncoupledKinematicParcelFoam") or "/usr/bin/x"), "mpirun")


def agglo_run(folder, p):
    """An agglo run folder whose one frame holds the particles p (x, d, U)."""
    from agglo.output import write_h5
    os.makedirs(folder, exist_ok=True)
    fr = dict(time=0.0, step=0, x=p["x"], v=p["U"], r=0.5 * np.asarray(p["d"]))
    write_h5(os.path.join(folder, "timeseries.h5"), {"frame_00000": dict(fr, _attrs=dict(time=0.0, step=0))})
    with open(os.path.join(folder, "summary.json"), "w") as f:
        f.write("{}")
    return str(folder)


def cloud_count(folder):
    """The particle count of an OpenFOAM cloud's positions file (the number before its list)."""
    import re
    txt = open(os.path.join(folder, "positions")).read()
    return int(re.search(r"\n(\d+)\s*\n\(", txt[txt.index("}") + 1:]).group(1))


def tree(folder):
    return {os.path.relpath(os.path.join(r, f), folder): open(os.path.join(r, f), "rb").read()
            for r, _, fs in os.walk(folder) for f in fs}


def _need():
    if not HAVE_FOAM or not os.path.isfile(foam_mpirun()):
        if os.environ.get("AGGLO_REQUIRE_PEERS") == "1":
            pytest.fail("peer missing: OpenFOAM with mpirun (apt-get install openfoam libopenfoam)")
        pytest.skip("OpenFOAM with mpirun not installed")


@pytest.mark.parametrize("split", ["(1 1 2)", "(2 1 1)"])
def test_plugin_fates_serial_equal_two_ranks(split, tmp_path, capsys):
    """(1 1 2): both ranks inject; (2 1 1): every particle starts on rank 0 and crosses to rank 1."""
    _need()
    from agglo import Material
    from coupling import cases
    from coupling.plugin import build, configure, fates, foam_env
    lib = build()
    mat = Material().with_(rho=2500.0)
    n = 3000
    logs = {}
    for mode in ("serial", "parallel"):
        case = str(tmp_path / mode)
        p = cases.channel_case(case, n)
        configure(case, lib, material=mat)
        if mode == "serial":
            logs[mode] = cases.run_foam(["icoUncoupledKinematicParcelFoam"], case)
            continue
        with open(os.path.join(case, "system", "decomposeParDict"), "w") as f:
            f.write("FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }\n"
                    f"numberOfSubdomains 2;\nmethod simple;\nsimpleCoeffs {{ n {split}; delta 0.001; }}\n")
        cases.run_foam(["decomposePar", "-force"], case)
        run = agglo_run(tmp_path / "run", p)
        assert main(["export", "openfoam", run, "--case", case, "--cloud", "demView", "--injection", "demInput"]) == 0
        assert "processor0 .. processor1" in capsys.readouterr().out
        per_rank = np.array([cloud_count(os.path.join(case, f"processor{k}", "0", "lagrangian", "demInput"))
                             for k in range(2)])
        assert per_rank.sum() == n
        env = dict(foam_env(), OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
        r = subprocess.run([foam_mpirun(), "-np", "2", "icoUncoupledKinematicParcelFoam", "-parallel"], cwd=case,
                           capture_output=True, text=True, env=env)
        assert r.returncode == 0, (r.stdout + r.stderr)[-2000:]
        logs[mode] = r.stdout
    fs, fp = fates(logs["serial"]), fates(logs["parallel"])
    with capsys.disabled():
        print(f"\n  plugin fates {split}, particles per rank {per_rank.tolist()}: serial {fs} / 2 ranks {fp}")
    assert fs[0]["ymin"][0] > 0.2 * n
    assert fp == fs
    if split == "(1 1 2)":
        assert np.all(per_rank > 0.3 * n)
    else:
        assert per_rank.tolist() == [n, 0]


def test_export_into_a_decomposed_case_keeps_the_users_processor_cloud(tmp_path, capsys):
    """A processor cloud of the injection's name that agglo did not write (no whole-case cloud of agglo's
    behind it) is refused with one line, exit 2, and the case is left exactly as it was."""
    _need()
    from coupling import cases
    case = str(tmp_path / "case")
    p = cases.channel_case(case, 50)
    with open(os.path.join(case, "system", "decomposeParDict"), "w") as f:
        f.write("FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }\n"
                "numberOfSubdomains 2;\nmethod simple;\nsimpleCoeffs { n (1 1 2); delta 0.001; }\n")
    cases.run_foam(["decomposePar", "-force"], case)
    mine = os.path.join(case, "processor1", "0", "lagrangian", "myInput")
    os.makedirs(mine)
    with open(os.path.join(mine, "positions"), "w") as f:
        f.write("my own particles\n")
    before = tree(case)
    run = agglo_run(tmp_path / "run", p)
    capsys.readouterr()
    assert main(["export", "openfoam", run, "--case", case, "--cloud", "demView", "--injection", "myInput"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "0/lagrangian/myInput/positions in " in err[0], err
    assert "processor1 was not written by agglo" in err[0], err
    assert tree(case) == before
