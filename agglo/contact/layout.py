"""Array layouts shared by every contact law and both engines, assembled from the laws' declarations.

Kernels take plain float64 arrays of one row per contact; the slots of a row are named by module-level
integers of this module (compile-time constants for numba), e.g. ``L.P_MU``, ``L.H_XT``, ``L.G_FCRIT``.
Nobody writes an index by hand: each contact law module (agglo/contact/jkr.py, damping.py, sliding.py,
rolling.py, twisting.py) calls :func:`declare` at import with the names it reads or writes, and a name
gets the next free slot the first time any law declares it (a name several laws use is one slot). The
package ``agglo.contact`` imports the laws in a fixed order (normal, damping, sliding, rolling,
twisting), then the engines' own slots, then calls :func:`freeze`; so the layout is the same in every
process, and a law added later only appends.

``p`` -- per-contact parameters ``P_*`` (built once per pair of materials, see
         :func:`agglo.contact.params.fill_params`); NP slots.
``h`` -- per-contact history ``H_*``, carried from step to step (and across neighbour-list rebuilds);
         NH slots. H_BOND (slot 0) is the engines' bonded flag.
``g`` -- per-evaluation output ``G_*`` of a law: generalized forces by mechanism, stored energies and
         the energy increments of this evaluation, and what one law hands to another (the normal law's
         critical normal force G_FCRIT for the friction limits, its damping coefficient G_ETA); NG slots.
"""
KINDS = {"params": "P", "history": "H", "output": "G"}
NP = NH = NG = 0
SLOTS = {"P": {}, "H": {}, "G": {}}     # prefix -> {name: (first index, width)}
OWNERS = {}                             # "P_MU" -> the laws that declared it
_frozen = False


def declare(law, params=(), history=(), output=()):
    """Declare the slots law ``law`` uses: each entry a NAME or (NAME, width). A new name takes the next
    free index of its array; a name declared before (by another law) must have the same width and shares
    its slot. Sets the module constants ``P_NAME``/``H_NAME``/``G_NAME`` and NP, NH, NG."""
    if _frozen:
        raise RuntimeError(f"layout frozen: {law} declares slots after agglo.contact was assembled")
    g = globals()
    for kind, entries in (("params", params), ("history", history), ("output", output)):
        pre = KINDS[kind]
        table = SLOTS[pre]
        for e in entries:
            name, width = (e, 1) if isinstance(e, str) else e
            if name in table:
                if table[name][1] != width:
                    raise ValueError(f"{law}: {pre}_{name} width {width}, declared before with {table[name][1]}")
            else:
                size = "N" + pre
                table[name] = (g[size], width)
                g[f"{pre}_{name}"] = g[size]
                g[size] += width
            OWNERS.setdefault(f"{pre}_{name}", []).append(law)


def freeze():
    global _frozen
    _frozen = True


def describe():
    """The assembled layout as text lines: array, slot name, index, width, the laws that declared it."""
    out = []
    for pre, table in SLOTS.items():
        for name, (i, w) in table.items():
            out.append(f"{pre}_{name:8s} {i:3d} {w}  {', '.join(OWNERS[f'{pre}_{name}'])}")
    return out


declare("engine", history=("BOND",))
