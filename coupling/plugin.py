"""The sticking criterion inside OpenFOAM: build the ``aggloCriterion`` patch interaction library and
configure a case to use it.

``agglo openfoam-plugin build``
    Debian's OpenFOAM v1912 ships no headers and no wmake. The build fetches the exact matching source tree
    (``apt-get source openfoam=<installed version>``; without a system ``deb-src`` entry, through an apt state
    of its own in the cache, derived from the machine's entry openfoam came from, so the system's package
    configuration is never changed and no root is needed), builds wmake, makes the lnInclude folders of the
    libraries the model includes (no OpenFOAM library is rebuilt) and compiles ``coupling/openfoam_plugin/`` with ``wmake libso`` (about 25 s). Everything goes
    under the cache folder (``$AGGLO_CACHE_DIR`` or ``~/.cache/agglo``); a second build with unchanged
    sources is a no-op. The one library registers the model for the kinematic, colliding and MPPIC clouds.

``agglo openfoam-plugin configure CASE``
    Writes ``patchInteractionModel aggloCriterion;`` and its coefficients into
    ``constant/<cloud>Properties`` and ``libs ("…/libaggloCriterion.so");`` into ``system/controlDict``.
    The coefficients are the shipped fit (criteria/data/coefficients.json) and, per wall patch, the groups
    of the particle/wall material pair (:func:`criteria.formula.wall_groups`), so refitting or changing a
    material needs no recompiling. The particle density is the cloud's ``rho0`` (OpenFOAM's parcel mass).
"""
from __future__ import annotations

import hashlib
import os
import re
import shlex
import shutil
import subprocess
import sys

from agglo.errors import InputError

from .foamfile import blank_comments, depth_at, dict_text, read_boundary, strip

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(HERE, "openfoam_plugin")
LIB_NAME = "libaggloCriterion.so"
LN_INCLUDE = ("OpenFOAM", "OSspecific/POSIX", "finiteVolume", "meshTools", "lagrangian/basic",
              "lagrangian/intermediate", "lagrangian/distributionModels", "regionModels/regionModel",
              "regionModels/surfaceFilmModels", "transportModels/compressible", "thermophysicalModels/basic",
              "thermophysicalModels/specie", "dynamicMesh", "fileFormats", "surfMesh")
SOLVER_CLOUD = {
    "icoUncoupledKinematicParcelFoam": "basicKinematicCollidingCloud",
    "icoUncoupledKinematicParcelDyMFoam": "basicKinematicCollidingCloud",
    "DPMFoam": "basicKinematicCollidingCloud", "DPMDyMFoam": "basicKinematicCollidingCloud",
    "MPPICFoam": "basicKinematicMPPICCloud", "MPPICDyMFoam": "basicKinematicMPPICCloud",
    "MPPICInterFoam": "basicKinematicMPPICCloud",
    "uncoupledKinematicParcelFoam": "basicKinematicCloud", "uncoupledKinematicParcelDyMFoam": "basicKinematicCloud",
}


def _criterion_header():
    from criteria.formula import c_header
    return c_header()


def cache_dir():
    from agglo.kernels import cache_root
    return str(cache_root())


def source_files(root=SRC):
    """The plugin's sources, relative to ``root``: what the build reads and copies (.C, .H and Make/)."""
    out = []
    for folder, _, files in os.walk(root):
        for f in files:
            rel = os.path.relpath(os.path.join(folder, f), root)
            if f.endswith((".C", ".H")) or rel.split(os.sep)[0] == "Make":
                out.append(rel)
    return sorted(out)


def _sources_hash():
    h = hashlib.sha256()
    with open(_criterion_header(), "rb") as fh:            # the criterion the plugin includes
        h.update(fh.read())
    for rel in source_files():
        with open(os.path.join(SRC, rel), "rb") as fh:
            h.update(os.path.basename(rel).encode() + fh.read())
    return h.hexdigest()[:12]


def installed_version():
    p = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "openfoam"], capture_output=True, text=True)
    if p.returncode != 0 or not p.stdout.strip():
        raise InputError("OpenFOAM is not installed (apt-get install openfoam libopenfoam); "
                         "the plugin is built against the installed version")
    return p.stdout.strip()


def foam_env():
    """Environment for running the Debian OpenFOAM binaries (WM_PROJECT_DIR = the package's share folder)."""
    env = dict(os.environ)
    if not env.get("WM_PROJECT_DIR"):
        for d in ("/usr/share/openfoam", "/usr/lib/openfoam/openfoam1912"):
            if os.path.isfile(os.path.join(d, "etc", "controlDict")):
                env["WM_PROJECT_DIR"] = d
                break
    return env


def _sh(script, log, cwd=None):
    with open(log, "a") as fh:
        p = subprocess.run(["bash", "-c", script], stdout=fh, stderr=subprocess.STDOUT, cwd=cwd)
    if p.returncode:
        with open(log) as fh:
            tail = fh.read()[-1500:]
        raise RuntimeError(f"plugin build step failed (log: {log}):\n{tail}")


def _tree_path():
    upstream = installed_version().split("-")[0]
    return os.path.join(cache_dir(), "openfoam-src", f"openfoam-{upstream}")


def _system_has_sources():
    p = subprocess.run(["apt-cache", "showsrc", "openfoam"], capture_output=True, text=True)
    return p.returncode == 0 and "Package: openfoam" in p.stdout


def sources_unavailable():
    """None if the build can get the OpenFOAM sources without changing the system: already in the cache,
    through a configured deb-src entry, or through the cache's own apt state (:func:`private_apt`); else
    the reason, one line."""
    if os.path.isfile(os.path.join(_tree_path(), "etc", "bashrc")) or _system_has_sources():
        return None
    try:
        deb_src_entry(origin_uri())
    except InputError as e:
        return f"the plugin build needs the OpenFOAM sources (apt-get source openfoam): {e}"
    return None


def private_apt(log):
    """apt options for an apt state of our own under the cache: the deb-src twin of the entry openfoam was
    installed from (:func:`deb_src_entry`), its index fetched by ``apt-get update`` into the cache. The
    system's package sources and lists are not touched, and no root is needed."""
    state = os.path.join(cache_dir(), "apt")
    for d in ("lists/partial", "cache/archives/partial", "sources.list.d"):
        os.makedirs(os.path.join(state, d), exist_ok=True)
    name, text = deb_src_entry(origin_uri())
    from agglo.io import write_text
    write_text(os.path.join(state, "sources.list.d", name), text)
    write_text(os.path.join(state, "sources.list"), "")
    q = shlex.quote
    opts = [f"-o {q(f'Dir::State::Lists={state}/lists')}", f"-o {q(f'Dir::Etc::SourceList={state}/sources.list')}",
            f"-o {q(f'Dir::Etc::SourceParts={state}/sources.list.d')}", f"-o {q(f'Dir::Cache={state}/cache')}"]
    if os.geteuid() == 0:          # else apt would hand the download to its _apt user, who cannot write here
        opts.append("-o APT::Sandbox::User=root")
    opts = " ".join(opts)
    _sh(f"apt-get -q {opts} update", log)
    return opts


def source_tree(log):
    """The OpenFOAM source tree matching the installed package, fetched once into the cache (through the
    system's deb-src entry if there is one, else through :func:`private_apt`)."""
    ver = installed_version()
    tree = _tree_path()
    if os.path.isfile(os.path.join(tree, "etc", "bashrc")):
        return tree
    why = sources_unavailable()
    if why:
        raise InputError(why)
    root = os.path.dirname(tree)
    os.makedirs(root, exist_ok=True)
    print(f"fetching the OpenFOAM {ver} sources once into {root} ...", file=sys.stderr)
    opts = "" if _system_has_sources() else private_apt(log)
    _sh(f"apt-get -qq {opts} source openfoam={ver}", log, cwd=root)
    if not os.path.isfile(os.path.join(tree, "etc", "bashrc")):
        raise RuntimeError(f"apt-get source did not unpack {tree} (log: {log})")
    return tree


APT = "/etc/apt"


def origin_uri(package="openfoam"):
    """The archive address the installed ``package`` came from (from ``apt-cache policy``)."""
    p = subprocess.run(["apt-cache", "policy", package], capture_output=True, text=True)
    lines = p.stdout.splitlines()
    for k, ln in enumerate(lines):
        if ln.lstrip().startswith("***"):
            for nxt in lines[k + 1:]:
                m = re.match(r"\s+\d+\s+(\S+://\S+)\s+\S+", nxt)
                if m:
                    return m.group(1).rstrip("/")
    raise InputError(f"apt-cache policy {package}: cannot tell which package source {package} came from")


def deb_src_entry(uri, apt=APT):
    """The deb-src twin of the machine's own ``deb`` entry for ``uri``: (file name, text). Reads the
    deb822 ``.sources`` files and the one-line ``sources.list`` format; the address is the machine's own."""
    import glob
    for path in sorted(glob.glob(os.path.join(apt, "sources.list.d", "*.sources"))):
        with open(path) as fh:
            for stanza in re.split(r"\n\s*\n", fh.read()):
                f = dict(re.findall(r"(?m)^([\w-]+):[ \t]*(.*)$", stanza))
                if "deb" in f.get("Types", "").split() and f.get("Enabled", "yes").lower() != "no" \
                        and uri in [u.rstrip("/") for u in f.get("URIs", "").split()]:
                    body = [("Types: deb-src" if ln.startswith("Types:") else ln) for ln in stanza.strip().splitlines()
                            if not ln.lstrip().startswith("#")]
                    return "agglo-deb-src.sources", "\n".join(body) + "\n"
    lists = [os.path.join(apt, "sources.list")] + sorted(glob.glob(os.path.join(apt, "sources.list.d", "*.list")))
    for path in lists:
        try:
            with open(path) as fh:
                text = fh.read()
        except OSError:
            continue
        for ln in text.splitlines():
            m = re.match(r"\s*deb(\s+\[[^]]*\])?\s+(\S+)\s+(.*)$", ln)
            if m and m.group(2).rstrip("/") == uri:
                return "agglo-deb-src.list", f"deb-src{m.group(1) or ''} {m.group(2)} {m.group(3)}\n"
    raise InputError(f"no deb entry for {uri} in {apt}/sources.list(.d) to take a deb-src entry from; add a "
                     "deb-src entry for openfoam and run apt-get update")


def build():
    """Build (or reuse) the library; returns its absolute path."""
    out = os.path.join(cache_dir(), "openfoam-plugin", _sources_hash())
    lib = os.path.join(out, "lib", LIB_NAME)
    if os.path.isfile(lib):
        return lib
    if re.search(r"\s", cache_dir()):
        raise InputError(f"cache folder {cache_dir()!r}: OpenFOAM's wmake cannot build in a path with white "
                         "space; set AGGLO_CACHE_DIR to a folder without it")
    os.makedirs(out, exist_ok=True)
    log = os.path.join(out, "build.log")
    tree = source_tree(log)
    print(f"building the aggloCriterion library into {out} (about a minute) ...", file=sys.stderr)
    q = shlex.quote         # (the cache folder may have white space in its path)
    bashrc = (f"export FOAM_INST_DIR={q(os.path.dirname(tree))}; set +eu; . {q(os.path.join(tree, 'etc', 'bashrc'))}; "
              "set -e")
    if not any(os.path.isfile(os.path.join(tree, "platforms", "tools", t, "wmkdepend"))
               for t in (os.listdir(os.path.join(tree, "platforms", "tools"))
                         if os.path.isdir(os.path.join(tree, "platforms", "tools")) else ())):
        _sh(f"{bashrc}; cd {q(tree)} && wmake/src/Allmake", log)
    _sh(f"{bashrc}; cd {q(os.path.join(tree, 'src'))} && " + " && ".join(f"wmakeLnInclude -u {d}" for d in LN_INCLUDE),
        log)
    work = os.path.join(out, "src")
    shutil.rmtree(work, ignore_errors=True)
    for rel in source_files():
        os.makedirs(os.path.dirname(os.path.join(work, rel)), exist_ok=True)
        shutil.copy(os.path.join(SRC, rel), os.path.join(work, rel))
    shutil.copy(_criterion_header(), work)
    _sh(f"{bashrc}; export FOAM_USER_LIBBIN={q(os.path.join(out, 'lib'))}; cd {q(work)} && wmake libso", log)
    if not os.path.isfile(lib):
        raise RuntimeError(f"wmake finished but {lib} is missing (log: {log})")
    return lib


# ---------------------------------------------------------------------- configure
def _read(path):
    with open(path) as fh:
        return fh.read()


def _entry(text, key):
    m = re.search(rf"(?m)^\s*{key}\s+([^;]+);", strip(text))
    return m.group(1).strip() if m else None


def case_densities(case):
    """{cloud properties file name: rho0} of every ``constant/*CloudProperties`` of a case that sets rho0
    (OpenFOAM's constantProperties: the parcels' density)."""
    const = os.path.join(case, "constant")
    out = {}
    for f in sorted(os.listdir(const)) if os.path.isdir(const) else []:
        if f.endswith("CloudProperties") and os.path.isfile(os.path.join(const, f)):
            v = _entry(_read(os.path.join(const, f)), "rho0")
            if v is not None:
                try:
                    out[f] = float(v)
                except ValueError:
                    raise InputError(f"{os.path.join(const, f)}: rho0 {v!r} is not a number") from None
    return out


def patches(case):
    """[(name, type)] from constant/polyMesh/boundary."""
    path = os.path.join(case, "constant", "polyMesh", "boundary")
    if not os.path.isfile(path):
        raise InputError(f"{case}: no mesh (constant/polyMesh/boundary is missing; run blockMesh first)")
    return [(name, typ) for name, typ, _, _ in read_boundary(path)]


def _remove_block(text, key):
    m = re.search(rf"\n[ \t]*{key}\s*\{{", blank_comments(text))
    if not m:
        return text
    depth, i = 0, m.end() - 1
    while i < len(text):
        depth += {"{": 1, "}": -1}.get(text[i], 0)
        if depth == 0:
            break
        i += 1
    return text[:m.start()] + text[i + 1:]


SIZE_KEYS = ("value", "minValue", "maxValue", "expectation", "d")


def parcel_diameters(case, text):
    """(smallest, largest, where) parcel diameter the case's injection models can make, from their
    ``sizeDistribution`` entries (value, minValue, maxValue, expectation, d) and the ``d`` field of the
    clouds that ``injectedParticleInjection`` models read; None if the case names none."""
    import glob
    from .foamfile import read_list
    body = strip(text)
    sizes, where = [], []
    for m in re.finditer(r"sizeDistribution\s*\{", body):
        depth, i = 1, m.end()
        while depth and i < len(body):
            depth += {"{": 1, "}": -1}.get(body[i], 0)
            i += 1
        got = [float(v) for v in re.findall(rf"\b(?:{'|'.join(SIZE_KEYS)})\s+([-+0-9.eE]+)\s*;", body[m.end():i])]
        sizes += got
        where += ["sizeDistribution"] if got else []
    for inj in re.findall(r"\bcloud\s+(\w+)\s*;", body):       # (the input of injectedParticleInjection)
        for f in sorted(glob.glob(os.path.join(glob.escape(case), "*", "lagrangian", inj, "d")))[:1]:
            try:
                sizes += [float(v) for v in read_list(f)]
                where.append(os.path.relpath(f, case))
            except (ValueError, OSError):
                pass
    sizes = [v for v in sizes if v > 0]
    return (min(sizes), max(sizes), " and ".join(sorted(set(where)))) if sizes else None


def case_notes(case, props, text, material, material_given):
    """One-line remarks on what configure leaves aside: the case's own elastic data (used by OpenFOAM's
    models, not by the criterion), parcels outside the criterion's fitted size range, and a collision
    model that keeps parcels off the walls (so the patch interaction, and the criterion, never run)."""
    from criteria.formula import coefficients
    notes = []
    own = {k: _entry(text, k) for k in ("youngsModulus", "poissonsRatio")}
    used = {"youngsModulus": ("E", material.E), "poissonsRatio": ("nu", material.nu)}
    ignored = [f"{k} {v}" for k, v in own.items() if v is not None and not material_given.get(used[k][0])
               and _float_or_none(v) != used[k][1]]
    if ignored:
        notes.append(f"{props}: the case's {' and '.join(ignored)} are not used by the criterion, which uses "
                     f"E = {material.E:g} Pa, nu = {material.nu:g} (give --E/--nu to choose)")
    dom = coefficients()[1]["domain"]["radius"]
    dia = parcel_diameters(case, text)
    if dia and (dia[0] < 2 * dom[0] * 0.5 or dia[1] > 2 * dom[1] * 2):
        notes.append(f"parcel diameters {dia[0]:.3g} .. {dia[1]:.3g} m ({dia[2]}) reach far outside the diameters "
                     f"the criterion was fitted on ({2 * dom[0]:.3g} .. {2 * dom[1]:.3g} m): its decisions there "
                     "are extrapolations")
    coll = _entry(text, "collisionModel")
    if coll not in (None, "none"):
        wall = _entry(text, "wallModel")
        notes.append(f"{props}: collisionModel {coll}"
                     + (f" (wallModel {wall})" if wall else "")
                     + " resolves wall contacts itself and keeps parcel centres off the wall faces, so the "
                       "patch interaction model (aggloCriterion) never fires there; set collisionModel none "
                       "for the criterion to decide wall impacts")
    return notes


def _float_or_none(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def configure(case, lib, cloud="kinematicCloud", material=None, wall_materials=None, log_impacts=False,
              material_given=None, warn=None, fibre_radii=None):
    """Point the case's cloud at aggloCriterion. ``wall_materials``: one Material for every wall patch, or
    {patch name: Material} (default: the particle material). ``material_given``: {key: True} for the
    material values the user chose (the others are defaults; see :func:`case_notes`). ``warn``: called with
    each one-line note (default: printed on stderr). ``fibre_radii``: {wall patch: RC [m]} makes those
    patches fibres of radius RC for the criterion (impacts normal to the fibre axis; criteria.Fibre). The edited files keep their modes. Returns a short
    report."""
    from agglo import Material
    from criteria.formula import check_fibre_radius, coefficients, wall_groups
    warn = warn or (lambda line: print(f"agglo: note: {line}", file=sys.stderr))
    ctl = os.path.join(case, "system", "controlDict")
    props = os.path.join(case, "constant", f"{cloud}Properties")
    for f in (ctl, props):
        if not os.path.isfile(f):
            raise InputError(f"{case}: {os.path.relpath(f, case)} is missing (is CASE an OpenFOAM case with a "
                             f"cloud named {cloud}?)")
    app = _entry(_read(ctl), "application")
    if app not in SOLVER_CLOUD:
        raise InputError(f"application {app!r} in {ctl}: unsupported cloud type; aggloCriterion is registered "
                         f"for the kinematic, colliding and MPPIC clouds of {', '.join(sorted(SOLVER_CLOUD))}")
    walls = [n for n, t in patches(case) if t == "wall"]
    if not walls:
        raise InputError(f"{case}: the mesh has no wall patch for the criterion to act on")
    text = _read(props)
    rho0 = _entry(text, "rho0")
    material = (material or Material())
    if rho0 is not None:
        material = material.with_(rho=float(rho0))
    if wall_materials is not None and not isinstance(wall_materials, dict):
        wall_materials = {w: wall_materials for w in walls}
    unknown = set(wall_materials or {}) - set(walls)
    if unknown:
        raise InputError(f"wall material given for {sorted(unknown)}, which are not wall patches; wall "
                         f"patches: {walls}")
    _, meta = coefficients()
    per_patch = {w: wall_groups(material, (wall_materials or {}).get(w, material)) for w in walls}
    for w, rc in (fibre_radii or {}).items():
        if w not in walls:
            raise InputError(f"--fibre-radius {w}: not a wall patch; wall patches: {walls}")
        per_patch[w]["fibreRadius"] = check_fibre_radius(f"--fibre-radius {w}={rc!r}", rc)
    coeffs = {"coef": dict(meta["coef"]), "logImpacts": bool(log_impacts), "patches": per_patch}
    text = _remove_block(text, "aggloCriterionCoeffs")
    entries = list(re.finditer(r"\bpatchInteractionModel\s+\w+\s*;", blank_comments(text)))
    if len(entries) != 1:     # (one outside comments: a commented-out entry is not the cloud's)
        raise InputError(f"{props}: " + ("no 'patchInteractionModel' entry" if not entries else
                                          f"{len(entries)} 'patchInteractionModel' entries") +
                         " outside comments; configure edits the one entry of the cloud's subModels")
    if not os.path.isfile(lib):
        raise InputError(f"--lib {lib}: no such file (build the library with agglo openfoam-plugin build)")
    if re.search(r"\s", os.path.abspath(case)):
        warn(f"the case path {os.path.abspath(case)!r} has white space, which OpenFOAM's solvers cannot open "
             "(they stop with 'cannot open root directory'); move or link the case to a path without it")
    for line in case_notes(case, props, text, material, material_given or {}):
        warn(line)
    block = ("patchInteractionModel aggloCriterion;\n\n    // written by agglo openfoam-plugin configure: "
             f"{meta['provenance']}\n    aggloCriterionCoeffs\n    {{\n{dict_text(coeffs, 8)}    }}\n")
    m = entries[0]
    text = text[:m.start()] + block + text[m.end():]
    from agglo.io import folder_lock, write_texts
    ctext = _with_library(_read(ctl), os.path.abspath(lib))
    with folder_lock(case, shared=True):
        try:
            write_texts({props: text, ctl: ctext})       # both or neither: a half-configured case runs wrongly
        except OSError as e:
            raise InputError(f"{case}: cannot write {e.filename or 'the case'} ({e.strerror or e}); "
                             "the case is unchanged") from None
    return (f"{case}: {cloud} ({SOLVER_CLOUD[app]}, {app}) uses aggloCriterion on wall patches {walls}; particle "
            f"rho = {material.rho:g} kg/m^3 (rho0); library {lib}")


def _with_library(ctext, lib):
    """controlDict text whose top-level ``libs`` entry (the last, which OpenFOAM uses; a new one if there is
    none) lists ``lib`` after the case's own libraries; an earlier aggloCriterion library is dropped from it.
    Entries in comments and in sub-dictionaries (a function object's libs) are left as they are."""
    code = blank_comments(ctext)
    top = [m for m in re.finditer(r"\blibs\s*\(([^)]*)\)\s*;", code) if depth_at(code, m.start()) == 0]
    ours = f'"{lib}"'
    if not top:
        return ctext.rstrip() + f"\n\nlibs ({ours});\n"
    m = top[-1]
    for t in re.finditer(r'"[^"]*"|[^\s"]+', m.group(1)):      # (the rest of the list is kept as it is)
        if os.path.basename(t.group(0).strip('"')) == LIB_NAME:
            a, b = m.start(1) + t.start(), m.start(1) + t.end()
            return ctext[:a] + ours + ctext[b:]
    return ctext[:m.end(1)].rstrip() + f" {ours}" + ctext[m.end(1):]


def fates(log):
    """{patch: (stick, rebound)} from the last "Parcel fate (aggloCriterion)" block per patch of a solver log,
    and the parcels that escaped through open patches (OpenFOAM's own "Parcel fate: system" line)."""
    out = {m.group(1): (int(m.group(2)), int(m.group(3))) for m in re.finditer(
        r"Parcel fate \(aggloCriterion\): patch (\w+)\s+- stick\s+=\s+(\d+), \S+\s+- rebound\s+=\s+(\d+)", log)}
    esc = re.findall(r"Parcel fate: system \(number, mass\)\s+- escape\s+=\s+(\d+)", log)
    return out, int(esc[-1]) if esc else 0
