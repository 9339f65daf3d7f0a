"""The many-body engine's state as named containers, defined once for the engine (agglo.engine.System), its
kernels (agglo/templates/many.py), the checkpoint (agglo.run) and the run loop.

Each container is a :func:`collections.namedtuple` of numpy arrays: numba compiles it as a typed tuple, so
a kernel takes a few named arguments instead of ~50 positional arrays and reads ``P.x``, ``C.h`` by name at
no cost (the field access is resolved at compile time). The containers are immutable; the arrays in them
are not (the kernels step them in place); a container whose arrays change size is rebuilt
(:meth:`_replace`). Columns of the small tally arrays are named by the integer constants below.

Particles (N rows): x v w F T fb (N,3) position, velocity, spin, force, torque, body force of the last
    evaluation; r invm invI (N,) radius, 1/m, 1/I; mat (N,) int material row; alive (N,) bool; xref (N,3)
    the positions at the last neighbour-list build.
Pairs (P listed pairs): ij (P,2) the particle indices i < j; h (P,NH) p (P,NP) g (P,NG) history,
    parameters and law output (agglo/contact/layout.py); n f ti tj (P,3) normal, force on i, torques on i
    and j; rel (P,2) energy released at breaks (R_HYST, R_SPRING); bond (P,) bool mirrors h[:, H_BOND];
    part (blocks, NMECH + NSLIP) per-block power sums and the step's slip dissipation and stiffness work
    (S_SLIDE ... S_STIFF; added to the tallies' totals each step, no per-pair row); start idx sgn own: the
    pairs of each particle (CSR, agglo.partition.particle_pairs; own: the particle of each entry).
Walls (NW walls): geom (NW,8) mat (NW,) int; h p g n rel slip as for the pairs, per particle and wall
    (N, NW, ...); part (blocks, NW + 1) per-block wall and body-force power sums.
Tallies: work (NMECH + 1) the kick-drift-kick work by mechanism (agglo.contact.wrench W_*) and of the
    body forces (W_BODY); totals (NTOT) the folded energy tallies (TOT_*); trav (2) the displacement
    bound since the last list build and the rebuild flag (TRAV_BOUND, TRAV_REBUILD); dbuf (N) scratch; busy (N)
    bool: F or T of the particle is not zero (set by kick_drift, kept by particle_pass; not a state).
Field: mp (NMAT, NM) the material table (agglo.materials M_*); lo Lb (3) box corner and edges; periodic
    (3) bool; gvec (3) gravity; fp, grid the flow's parameters and grid; gas (4) GAS_MU GAS_MFP GAS_RHO
    GAS_T; seed int (Brownian forces); rules (NRULE) what a contact is formed with beside its materials:
    RULE_BREAK_OVERLAP 1 (the bond breaks at -delta_C) or 0 (at the force minimum), RULE_DAMP_FACTOR the
    damping-mass factor (1, or sqrt 2 for damping_mass = "particle"), RULE_REGION_WALLS 1 when the walls
    LAMMPS takes as regions let go at zero overlap (region_walls = "lammps2025"), else 0.
"""
from collections import namedtuple

from .contact.wrench import NW as NMECH

Particles = namedtuple("Particles", "x v w F T fb r invm invI mat alive xref")
Pairs = namedtuple("Pairs", "ij h p g n f ti tj rel bond part start idx sgn own")
Walls = namedtuple("Walls", "geom mat h p g n rel slip part")
Tallies = namedtuple("Tallies", "work totals trav dbuf busy")
Field = namedtuple("Field", "mp lo Lb periodic gvec fp grid gas seed rules")

# released energy of a contact at a break: JKR hysteresis, springs
R_HYST, R_SPRING = 0, 1
NREL = 2
# slip dissipation since the last fold: sliding, rolling, twisting; stiffness-change work
S_SLIDE, S_ROLL, S_TWIST, S_STIFF = range(4)
NSLIP = 4
# folded energy tallies: released hysteresis, released springs, slip (S_* order), stiffness work, energy
# out (removed particles), energy in (injected particles)
TOT_HYST, TOT_SPRING, TOT_SLIDE, TOT_ROLL, TOT_TWIST, TOT_STIFF, TOT_OUT, TOT_IN = range(8)
NTOT = 8
# work slot of the body forces (gravity, drag, Brownian), after the mechanisms
W_BODY = NMECH
# neighbour-list travel: displacement bound, rebuild flag
TRAV_BOUND, TRAV_REBUILD = 0, 1
# gas properties
GAS_MU, GAS_MFP, GAS_RHO, GAS_T = range(4)
# the field's contact rules (values read when a contact forms, not kernel constants)
RULE_BREAK_OVERLAP, RULE_DAMP_FACTOR, RULE_REGION_WALLS = range(3)
NRULE = 3

# the arrays of the state that a checkpoint holds (not scratch, not derived), by System attribute
# (agglo.engine.System) and container field
CHECKPOINT_FIELDS = dict(
    particles=Particles._fields,
    pair_list=("ij", "h", "p", "g", "n", "rel"),
    wall_contacts=("h", "p", "g", "n", "rel", "slip"),
    tallies=("work", "totals", "trav"),
)
