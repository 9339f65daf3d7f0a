"""Sources, outflow and resume with sources, through the run loop (agglo.run.Runner), against what the
scene asks for, computed here:

- injection: particle k of a source enters at start + k/rate, so the count injected by time t is
  #{k < count: start + k/rate <= t} (exact, checked at every frame) and the count over any window is
  rate * window to within one particle;
- log-normal sizes: ln r is normal with mean ln(median) and standard deviation ln(gsd) (moments within
  their sampling error, and a Kolmogorov-Smirnov test); mono sizes are all the given radius;
- outflow: particles crossing a non-periodic face are removed, those crossing a periodic face wrap and
  stay, and the budget's "energy out" equals the kinetic energy the removed particles carried;
- resume with sources: N steps in one run equal N/2, stop, resume, N/2 more, in every state array and in
  the injected counts.
"""
import math

import numpy as np
import pytest

from agglo.run import STATE_ARRAYS, Runner
from agglo.scene import Scene

DT = 1e-8


def source_scene(sources, steps, dt=DT, **extra):
    d = {"scene": {"name": "src", "dt": dt, "seed": 7},
         "domain": {"lo": [0, 0, 0], "hi": [1e-3] * 3, "periodic": [False] * 3},
         "sources": sources, "output": {"every": 200, "vtk": False, "hdf5": False, "png": False},
         "stop": {"steps": steps}}
    d.update(extra)
    return Scene(d, "src.toml")


def box_region():
    return {"lo": [1e-4] * 3, "hi": [9e-4] * 3}


def test_injection_follows_the_rate_and_start(tmp_path):
    srcs = [dict(region=box_region(), rate=7.3e6, count=150, size={"dist": "mono", "radius": 1e-6},
                 velocity=[0, 0, 0]),
            dict(region=box_region(), rate=2.1e6, count=1000, start=4.0e-6,
                 size={"dist": "mono", "radius": 1.5e-6}, velocity=[0, 0, 0])]
    rn = Runner(source_scene(srcs, 4000), str(tmp_path / "o"), progress=False)
    rn.run()                                       # a frame (rn.series) every 200 steps
    times = np.array([fr["time"] for fr in rn.series])
    assert len(times) >= 20
    for fr in rn.series:
        t = fr["time"]
        n1 = min(150, int(np.sum(np.arange(150) / 7.3e6 <= t * (1 + 1e-12))))
        n2 = int(np.sum(4.0e-6 + np.arange(1000) / 2.1e6 <= t * (1 + 1e-12)))
        assert np.sum(fr["r"] == 1e-6) == n1 and np.sum(fr["r"] == 1.5e-6) == n2, t
    # the rate seen over a window that excludes the first particle, against the rate asked for
    late = [fr for fr in rn.series if fr["time"] >= 1e-5]
    n_a, n_b = (np.sum(fr["r"] == 1.5e-6) for fr in (late[0], late[-1]))
    window = late[-1]["time"] - late[0]["time"]
    assert abs((n_b - n_a) - 2.1e6 * window) <= 1
    assert rn.n_src == [150, n_b]


def test_injection_through_the_public_run(tmp_path):
    srcs = [dict(region=box_region(), rate=5e6, count=40, size={"dist": "mono", "radius": 1e-6},
                 velocity=[0, 0, 0])]
    summary = Runner(source_scene(srcs, 1000), str(tmp_path / "o"), progress=False).run()
    # 1000 steps = 1e-5 s; particles enter at k/rate = 0, 0.2 us, ...: 40 of 40 by 7.8 us
    assert summary["particles_injected"] == 40 and summary["particles_alive"] == 40
    summary = Runner(source_scene(srcs, 400), str(tmp_path / "p"), progress=False).run()
    assert summary["particles_injected"] == int(4e-6 * 5e6) + 1 == 21


def test_lognormal_sizes_follow_their_distribution(tmp_path):
    from scipy import stats
    n, median, gsd = 600, 0.8e-6, 1.4
    srcs = [dict(region=box_region(), rate=1e12, count=n, size={"dist": "lognormal", "median": median, "gsd": gsd},
                 velocity=[0, 0, 0])]
    # dt below the contact period of the smallest particles (the scene refuses a longer one)
    rn = Runner(source_scene(srcs, 1, dt=1e-9), str(tmp_path / "o"), progress=False)
    rn.run()                                       # all n are due by the end of the one step (n/rate < dt)
    s = rn.sysm
    assert s.count == n
    lr = np.log(s.r[:n])
    sig = math.log(gsd)
    # sample mean and standard deviation within 4 standard errors of ln(median) and ln(gsd)
    assert abs(lr.mean() - math.log(median)) < 4 * sig / math.sqrt(n)
    assert abs(lr.std(ddof=1) - sig) < 4 * sig / math.sqrt(2 * (n - 1))
    assert stats.kstest(s.r[:n], stats.lognorm(s=sig, scale=median).cdf).pvalue > 1e-3
    # and the test can tell: the same sample is not log-normal with gsd 1.2 or median 0.9 um
    assert stats.kstest(s.r[:n], stats.lognorm(s=math.log(1.2), scale=median).cdf).pvalue < 1e-4
    assert stats.kstest(s.r[:n], stats.lognorm(s=sig, scale=0.9e-6).cdf).pvalue < 1e-4


def test_mono_sizes_and_positions_inside_the_region(tmp_path):
    lo, hi = [1e-4, 2e-4, 3e-4], [5e-4, 2e-4, 6e-4]     # a plane region (zero extent in y)
    srcs = [dict(region={"lo": lo, "hi": hi}, rate=1e12, count=200, size={"dist": "mono", "radius": 1.2e-6},
                 velocity=[0.1, 0, 0])]
    rn = Runner(source_scene(srcs, 1), str(tmp_path / "o"), progress=False)
    rn.run()
    s = rn.sysm
    x = s.x[:200]                                  # particle 0 entered at t = 0 and moved one step
    assert s.count == 200 and np.all(s.r[:200] == 1.2e-6) and np.all(s.v[:200] == [0.1, 0, 0])
    assert np.all(x >= lo) and np.all(x <= np.add(hi, [0.1 * DT, 0, 0])) and np.all(x[:, 1] == 2e-4)
    # uniform in the region: the mean position within 4 standard errors of the centre
    c, half = (np.add(lo, hi) / 2)[[0, 2]], (np.subtract(hi, lo) / 2)[[0, 2]]
    assert np.all(np.abs(x[:, [0, 2]].mean(0) - c) < 4 * half / math.sqrt(3 * 200))


def test_outflow_removes_leavers_and_books_their_kinetic_energy(tmp_path):
    r, rho = 1e-6, 2500.0
    x = np.array([[9.5e-4, 5e-4, 5e-4], [9.5e-4, 3e-4, 5e-4], [5e-4, 5e-4, 5e-4], [1e-4, 9.99e-4, 2e-4],
                  [2e-4, 2e-4, 0.5e-4]])
    v = np.array([[20.0, 0, 0], [3.0, 1.0, 0], [0.5, 0, 0], [0, 5.0, 0], [0, 0, -7.0]])
    dt, steps = 2e-9, 5000                         # dt below the contact period at 20 m/s
    d = {"scene": {"name": "out", "dt": dt},
         "domain": {"lo": [0, 0, 0], "hi": [1e-3] * 3, "periodic": [False, True, False]},
         "particles": [{"positions": x.tolist(), "radius": r, "velocity": v.tolist(), "density": rho}],
         "output": {"every": steps, "vtk": False, "hdf5": False, "png": False}, "stop": {"steps": steps}}
    rn = Runner(Scene(d, "out.toml"), str(tmp_path / "o"), progress=False)
    summary = rn.run()
    T = steps * dt
    xe = x + v * T                                  # free flight (no forces, no contacts)
    leaves = np.any((xe[:, [0, 2]] < 0) | (xe[:, [0, 2]] > 1e-3), axis=1)
    assert leaves.tolist() == [True, False, False, False, True]   # particle 3 leaves through periodic y
    k = rn.sysm.slot_of(range(5))                  # a scene's system renumbers its slots: read by id
    assert rn.sysm.alive[k].tolist() == (~leaves).tolist() and summary["escaped"] == 2
    assert rn.sysm.x[k[3], 1] < 1e-4                # wrapped, kept
    m = 4 / 3 * math.pi * r ** 3 * rho
    ke_out = 0.5 * m * (v[leaves] ** 2).sum()
    E = summary["energy"]
    assert E["energy_out_removed"] == pytest.approx(ke_out, rel=1e-12)
    assert E["kinetic"] == pytest.approx(0.5 * m * (v[~leaves] ** 2).sum(), rel=1e-12)
    assert abs(E["closure_error"]) < 1e-12
    # outflow = false keeps them
    d["domain"]["outflow"] = False
    rn = Runner(Scene(d, "out.toml"), str(tmp_path / "p"), progress=False)
    summary = rn.run()
    assert rn.sysm.alive[:5].all() and summary["energy"]["energy_out_removed"] == 0.0


def fibre_scene(steps, checkpoint_every):
    """The demo's fibre scene cut down: 30 particles from a log-normal source into a cylinder in
    potential flow, so the run has injections, drag, wall contacts and deposits, and is cut mid-injection."""
    import os
    import tomllib
    path = os.path.join(os.path.dirname(__file__), "..", "examples", "fibre_deposition.toml")
    with open(path, "rb") as f:
        d = tomllib.load(f)
    d["sources"][0].update(count=30, rate=3e6)
    d["sources"][0]["region"] = {"lo": [-12e-6, -4e-6, 0.0], "hi": [-12e-6, 4e-6, 10e-6]}
    d["scene"]["dt"] = 2e-9
    d["output"] = {"every": 1000, "vtk": False, "hdf5": True, "png": False, "checkpoint_every": checkpoint_every}
    d["stop"] = {"steps": steps}
    return Scene(d, path)


@pytest.mark.slow
def test_resume_with_sources_equals_the_uninterrupted_run(tmp_path):
    N = 6000                                         # 12 us: 30 injected from 0 to 9.7 us, cut at 6 us
    full = Runner(fibre_scene(N, N // 2), str(tmp_path / "full"), progress=False)
    sf = full.run()
    half = Runner(fibre_scene(N // 2, N // 2), str(tmp_path / "cut"), progress=False)
    sh = half.run()
    assert sh["steps"] == N // 2 and 0 < sh["particles_injected"] < 30           # the cut is mid-injection
    res = Runner(fibre_scene(N, N // 2), str(tmp_path / "cut"), resume=True, progress=False)
    loaded, load = [], res._load                     # the state is read from the checkpoint inside run()
    res._load = lambda path: (load(path), loaded.append(res.sysm.step))
    sr = res.run()
    assert loaded == [N // 2]                        # it continued from the cut, not from the start
    assert sr["steps"] == N and res.n_src == full.n_src == [30]
    assert sf["wall_contacts"] > 0 and sf["deposited"] > 0       # the cut fell inside a run with deposits
    for k in STATE_ARRAYS:
        assert np.array_equal(getattr(full.sysm, k), getattr(res.sysm, k)), k
    for k in ("deposited", "particles_injected", "escaped", "contacts", "wall_contacts"):
        assert sf[k] == sr[k], k
    assert sf["energy"] == sr["energy"]
