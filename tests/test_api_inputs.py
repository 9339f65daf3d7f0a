"""What an attack on the Python API found (December 2026): inputs that crashed the process (a segmentation
fault in the many-body kernels), ran on silently with nonsense, or ended in a raw error deep inside. Each
is now refused with one line (ValueError or agglo.errors.InputError) naming the value and what is allowed."""
import math
import shutil

import numpy as np
import pytest

import agglo
import criteria
from agglo.engine import System
from agglo.errors import InputError

BOX = dict(box_lo=[-1e-5] * 3, box_hi=[2e-5] * 3, periodic=[False] * 3)
X2 = [[-1.05e-6, 0, 0], [1.05e-6, 0, 0]]
V2 = [[10.0, 0, 0], [-10.0, 0, 0]]


def system(**kw):
    args = dict(capacity=2, materials=[agglo.Material()], **BOX, dt=1e-11)
    args.update(kw)
    return System(args.pop("capacity"), args.pop("materials"), args.pop("box_lo"), args.pop("box_hi"),
                  args.pop("periodic"), **args)


@pytest.mark.parametrize("kw,needle", [
    (dict(r=[math.nan, 1e-6]), "r holds NaN or inf"),                 # these three were segmentation faults
    (dict(r=[math.inf, 1e-6]), "r holds NaN or inf"),
    (dict(mat=10 ** 9), r"mat \[1000000000, 1000000000\] is not one whole number in \[0, 1\)"),
    (dict(mat=-7), r"is not one whole number in \[0, 1\)"),
    (dict(r=[-1e-6, 1e-6]), r"particle 0's radius -1e-06 m is outside \[1e-09, 0.01\] m"),
    (dict(r=[1.0, 1e-6]), r"radius 1.0 m is outside"),
    (dict(r=["1e-6", "1e-6"]), "r is not numbers"),
    (dict(rho=-2500.0), r"particle 0's density -2500.0 kg/m\^3 is outside \[1, 100000\]"),
    (dict(rho=0.0), "density 0.0"),
    (dict(v=[[1e6, 0, 0], [0, 0, 0]]), r"particle 0's speed 1000000.0 m/s is above 1000 m/s"),
    (dict(x=[[1.0, 0, 0], [1.05e-6, 0, 0]]), r"particle 0's position \[1.0, 0.0, 0.0\] m is outside the box"),
    (dict(x=[[0.0, 0, 0]]), r"x has shape \(1, 3\), need \(2, 3\)"),
    (dict(x=[[math.nan, 0, 0], [1.05e-6, 0, 0]]), "x holds NaN or inf"),
    (dict(v=[[math.inf, 0, 0], [0, 0, 0]]), "v holds NaN or inf"),
    (dict(w=[[math.nan, 0, 0], [0, 0, 0]]), "w holds NaN or inf"),
])
def test_system_add_refuses_each_bad_value(kw, needle):
    args = dict(x=X2, v=V2, r=[1e-6, 1e-6], rho=2500.0, mat=0)
    args.update(kw)
    s = system()
    with pytest.raises(ValueError, match=needle):
        s.add(**args)
    assert s.count == 0 and not s.alive.any()


@pytest.mark.parametrize("kw,needle", [
    (dict(box_lo=[math.nan] * 3), "needs finite corners with lo < hi"),    # a segmentation fault in add
    (dict(box_lo=[1e-5] * 3, box_hi=[0.0] * 3), "needs finite corners with lo < hi"),
    (dict(box_lo=[0.0] * 2), "three values each"),
    (dict(dt=-1e-11), r"dt = -1e-11 is outside the allowed range \(0, inf\) s"),
    (dict(dt=math.nan), "dt = nan must be a finite number"),
    (dict(materials=[]), "no materials"),
    (dict(capacity=2.5), r"capacity = 2.5 is not a whole number in \[0, inf\)"),
    (dict(break_at="force"), "break_at 'force' is not one of overlap, pulloff_force"),   # was the force minimum
    (dict(damping_mass="total"), "damping_mass 'total' is not one of effective, particle"),   # was "effective"
    (dict(region_walls="lammps"), "region_walls 'lammps' is not one of agglo, lammps2025"),
])
def test_system_refuses_a_bad_box_step_or_material_list(kw, needle):
    with pytest.raises(ValueError, match=needle):
        system(**kw)


def test_contact_rules_are_values_of_one_kernel_and_the_contact_passes_are_shared():
    """Where a bond breaks, the damping mass and region_walls change values read when a contact forms (the
    field's rules), not the kernels; a scene with other pieces (a wall) has a step of its own and the same
    contact passes, which depend on the contact models alone. (No kernel is compiled here.)"""
    from agglo.state import RULE_BREAK_OVERLAP, RULE_DAMP_FACTOR, RULE_REGION_WALLS
    from agglo.walls import cylinder
    a = system()
    b = system(break_at="pulloff_force", damping_mass="particle")
    assert a.kernel is b.kernel and a.contact_kernel is b.contact_kernel
    assert list(a.field.rules) == [1.0, 1.0, 0.0] and b.field.rules[RULE_BREAK_OVERLAP] == 0.0
    assert b.field.rules[RULE_DAMP_FACTOR] == math.sqrt(2.0)
    walls = [cylinder([0, 0, 0], [0, 0, 1], 5e-6)]
    c = system(walls=walls, wall_materials=[0])
    d = system(walls=walls, wall_materials=[0], region_walls="lammps2025")
    assert c.kernel is d.kernel and c.kernel is not a.kernel and c.contact_kernel is a.contact_kernel
    assert c.field.rules[RULE_REGION_WALLS] == 0.0 and d.field.rules[RULE_REGION_WALLS] == 1.0
    from agglo.contact import DEFAULT_SELECTION
    other = system(sel=dict(DEFAULT_SELECTION, rolling="none"))
    assert other.contact_kernel is not a.contact_kernel


def test_system_run_and_remove_refuse_bad_counts_and_an_empty_system_keeps_time():
    s = system()
    s.run(100)                                  # no particles: the clock runs on (it was a numba TypingError)
    assert s.step == 100 and s.time == 100 * s.dt
    for bad in (10.5, -5, math.nan, True, "3"):
        with pytest.raises(ValueError, match=r"nsteps = .* is not a whole number in \[0, inf\)"):
            s.run(bad)
    s.add(X2, [[0.0, 0, 0], [0, 0, 0]], [1e-6, 1e-6], 2500.0)
    for bad in (5, -1, [0, 7], 0.5):
        with pytest.raises(ValueError, match="are not all slots of live particles"):
            s.remove(bad)
    s.remove(0)
    with pytest.raises(ValueError, match="are not all slots of live particles"):
        s.remove(0)                             # no longer live


@pytest.mark.parametrize("call,needle", [
    (lambda: criteria.vcn(math.nan, 2.5e-6, 2.5e-6), r"theta_deg = nan deg is outside \[0, 90\]"),
    (lambda: criteria.vcn(120, 2.5e-6, 2.5e-6), r"theta_deg = 120.0 deg is outside \[0, 90\]"),
    (lambda: criteria.vcn(-60, 2.5e-6, 2.5e-6), r"theta_deg = -60.0 deg"),
    (lambda: criteria.vcn(None, 2.5e-6, 2.5e-6), "give impact angles in degrees"),
    (lambda: criteria.vcn("60", 2.5e-6, 2.5e-6), "give impact angles in degrees"),
    (lambda: criteria.vcn(30, 1e-6, np.array([1e-6, 2e-6])), "one geometry at a time"),
    (lambda: criteria.vcn(30, 1e-6, criteria.Fibre([1e-6, 2e-6])), "one geometry at a time"),
    (lambda: criteria.pair_groups(1e-6, []), "one geometry at a time"),
    (lambda: criteria.vcn(30, "1e-6"), r"r1 = '1e-6' must be a number"),
    (lambda: criteria.vcn(30, 1e-6, ["1e-6"]), r"r2 = \['1e-6'\]: give radii in m"),
    (lambda: criteria.vcn(30, 1e-6, coef=[1.0, 2.0]), "coef: 2 values, need"),
    (lambda: criteria.vcn(30, 1e-6, coef=[math.nan] * 8), "need 8 finite numbers"),
    (lambda: criteria.outcome(0.1, 0, 2.5e-6, criteria.Fibre("abc")), r"Fibre\('abc'\): give the fibre radius"),
    (lambda: criteria.outcome(0.1, 0, 2.5e-6, criteria.Fibre(5e-6 + 1j)), "give the fibre radius in m"),
    (lambda: criteria.outcome(0.1, 0, 2.5e-6, ["2.5e-6"]), r"r2 = \['2.5e-6'\]"),
    (lambda: criteria.outcome(0.1, 0, 2.5e-6, material2=3), "material2 = 3: give an agglo.Material"),
])
def test_criterion_functions_refuse_bad_angles_geometries_and_coefficients(call, needle):
    with pytest.raises(InputError, match=needle):
        call()


def test_vcn_over_its_angle_range():
    """The accepted range's ends: head-on equals the head-on V_CN0, grazing (90 deg) has no normal speed."""
    v0 = criteria.pair_groups(2.5e-6, 2.5e-6)["v_cn0"]
    assert criteria.vcn(0, 2.5e-6, 2.5e-6) == pytest.approx(v0, rel=1e-12)
    assert criteria.vcn(90, 2.5e-6, 2.5e-6) < 1e-12 * v0


@pytest.mark.parametrize("call,needle", [
    (lambda: agglo.collide(omega1=5.0), r"omega1 = 5.0: give 3 components"),
    (lambda: agglo.critical_velocity(omega1=3.0), r"omega1 = 3.0: give 3 components"),
    (lambda: agglo.collide(damping="off"), r"damping = 'off': give True or False"),
    (lambda: agglo.collide(rolling=0.5), r"rolling = 0.5: give True or False"),
    (lambda: agglo.collide(history=True, history_points=math.nan), r"history_points = nan is not a whole number"),
    (lambda: agglo.collide(max_steps="100"), r"max_steps = '100' is not a whole number"),
    (lambda: agglo.collide(max_steps=math.inf), r"max_steps = inf is not a whole number"),
    (lambda: agglo.critical_velocity(v_min=1e4), r"v_min = 10000.0 is outside the allowed range \[1e-06, 1000\)"),
    (lambda: agglo.critical_velocity(v_min=50.0), r"v_min = 50 m/s is at or above the top of the scan"),
    (lambda: agglo.pair_properties(1e-6, None, 1e-6, agglo.Material()), "m1 = None: give an agglo.Material"),
])
def test_pair_functions_refuse_scalar_spins_loose_switches_and_bad_counts(call, needle):
    with pytest.raises(InputError, match=needle):
        call()


def test_model_switches_still_take_booleans():
    on, off = agglo.collide(v=0.2), agglo.collide(v=0.2, damping=False)
    assert on.inputs["models"]["damping"] == "viscous" and off.inputs["models"]["damping"] == "none"
    assert agglo.collide(v=0.2, damping=None).inputs["models"]["damping"] == "none"


@pytest.mark.peer(shutil.which("blockMesh") is not None,
                 "OpenFOAM (apt-get install openfoam libopenfoam openfoam-examples) is not installed")
def test_track_refuses_bad_crossings_materials_and_gravity(tmp_path):
    from coupling import cases, track
    case = str(tmp_path / "box")
    cases.impact_box(case, (0, 0, 0), (1e-3,) * 3, (4, 4, 4), walls=("ymin",), U=(0, -0.1, 0))
    x, v = np.array([[5e-4, 5e-4, 5e-4]]), np.array([[0, -0.5, 0]])
    for kw, needle in ((dict(max_crossings=0), r"max_crossings = 0 is not a whole number in \[1, inf\)"),
                       (dict(max_crossings=math.nan), "max_crossings = nan"),
                       (dict(max_crossings="10"), "max_crossings = '10'"),
                       (dict(material="glass"), "material = 'glass': give an agglo.Material"),
                       (dict(wall_materials=["ymin"]), r"wall_materials = \['ymin'\]: give a dict"),
                       (dict(wall_materials={"ymin": "steel"}), "give a dict of patch name -> agglo.Material"),
                       (dict(gravity="down"), "--gravity .*give three finite numbers")):
        with pytest.raises(InputError, match=needle):
            track.track(case, x, v, 2e-6, 0.01, **kw)


# what a second attack on the API and CLI found (this release): each ran on, or ended in a raw error
@pytest.mark.parametrize("call,needle", [
    # the material of the body that is not there was dropped (a result for another wall or sphere)
    (lambda: agglo.collide(r2="wall", material2=agglo.Material(E=2e11)),
     r"material2 is given, but r2 = wall makes body 2 a wall: give its material as wall_material"),
    (lambda: agglo.critical_velocity(r2=1e-6, wall_material=agglo.Material()),
     r"wall_material is given, but r2 = 1e-06 makes body 2 a sphere"),
    # a density above the range was let through (the fixed body's stand-in is Material.immovable only)
    (lambda: agglo.Material(rho=1e30), r"rho = 1e\+30 is outside the allowed range \[1, 100000\]"),
    # the answers that need no collision returned before the other arguments were checked
    (lambda: agglo.critical_velocity(material=agglo.Material(gamma=0), dt=-1.0), r"dt = -1.0 is outside"),
    (lambda: agglo.critical_velocity(material=agglo.Material(gamma=0), omega1="x"), "omega1 = 'x'"),
    (lambda: agglo.critical_velocity(material=agglo.Material(gamma=0), steps_per_period=-3), "steps_per_period"),
    (lambda: agglo.critical_velocity(material=agglo.Material(gamma=0), v_min="a"), "v_min = 'a' is not a number"),
    (lambda: agglo.critical_velocity(material=agglo.Material(gamma=0), omega1=[1e30, 0, 0]), "surface speed"),
    (lambda: agglo.critical_velocity(material=agglo.Material(gamma=10.0, E=1e5)),
     r"adhesion alone pulls the overlap past 20 % of the smaller radius"),
    # ints beyond a float (OverflowError), arrays for one value (numpy's 'truth value ... ambiguous')
    (lambda: agglo.Material(E=10 ** 400), r"E = 1000000000000000000\d*\.\.\. \(401 digits\) is beyond a float's"),
    (lambda: agglo.collide(v=10 ** 400), r"\(401 digits\) is beyond a float's range"),
    (lambda: agglo.Material(rho=np.ones((1, 2))), r"rho = array\(\[\[1., 1.\]\]\) is not a number"),
    (lambda: agglo.collide(b=1e-6, theta=np.array([0.0, 0.0])), r"theta = array\(\[0., 0.\]\) is not a number"),
    (lambda: agglo.collide(max_steps=np.array([5, 6])), r"max_steps = array\(\[5, 6\]\) is not a whole number"),
    (lambda: agglo.collide(kernel=np.array(["a", "b"])), "kernel = array"),
    (lambda: agglo.collide(break_at=np.array(["overlap"])), "break_at = array"),
    # a history's size is bounded (it was a 146 TiB allocation), and history is a switch
    (lambda: agglo.collide(history=True, history_points=10 ** 12),
     r"history_points = 1000000000000 is not a whole number in \[1, 1000000\]"),
    (lambda: agglo.collide(history="no"), r"history = 'no': give True or False"),
    # a wall does not spin (its omega2 was recorded and ignored)
    (lambda: agglo.collide(r2="wall", omega2=[0, 0, 1e6]), "body 2 is a wall, which does not spin"),
    # masked entries were computed as if valid
    (lambda: criteria.outcome(np.ma.array([0.1, 0.2], mask=[False, True]), 0.0, 2.5e-6), "masked entries"),
])
def test_second_attack_inputs_are_refused_in_one_line(call, needle):
    with pytest.raises(InputError, match=needle) as e:
        call()
    assert "\n" not in str(e.value)


def test_an_array_quoted_in_a_refusal_stays_on_its_line():
    with pytest.raises(InputError) as e:
        criteria.vcn(30, np.ones((2, 3)) * 0.1)
    assert "\n" not in str(e.value) and "one geometry at a time" in str(e.value)


def test_the_fixed_body_stand_in_is_made_only_by_immovable():
    """Material.immovable is the one way to the fixed body's density; the fibre run by the pair engine uses it
    and is as heavy as that density says (its partner's rebound is that of a wall within 1e-6)."""
    from agglo.materials import FIXED_BODY_RHO
    from criteria.sweep import fibre_as_sphere
    m = agglo.Material(E=2e11).immovable()
    assert m.rho == FIXED_BODY_RHO and m.E == 2e11 and m.immovable() == m
    rc, mf = fibre_as_sphere(1e-3, agglo.Material())
    big = agglo.collide(r2=rc, material2=mf, v=0.5, rolling=False)
    wall = agglo.collide(r2="wall", v=0.5, rolling=False)
    assert big.e_n == pytest.approx(wall.e_n, abs=2e-3)     # a 1 mm sphere: nearly flat
