"""Kernels composed from exactly the sub-models a run selects, cached on disk across processes.

numba caches module-level functions reliably, closures not (their cache key pickles the closure's
dispatchers, which is not byte-stable across processes). So a kernel is generated as a real module:
a header that imports the selected sub-model functions under the names the templates use
(the slot names of agglo.contact.SLOTS: ``normal, damping, sliding, rolling, twisting``) and sets the constants (``IS_WALL``...), followed by the text of
``templates/law.py`` and the engine's template.

Each template declares the names the generator must bind in one import from the marker module
``BOUND_BY_GENERATOR`` (so the template also reads as ordinary Python to linters); the generator strips
that import, and refuses (:class:`TemplateError`, at generation time) a template that uses a free name it
does not declare, declares a name it never uses, or declares a name the generator does not bind, and a
binding the template does not declare.

The module's file name carries a hash of its text and of the sources it is built from: the templates (in
the text), the generator (this file) and every agglo module the text imports, transitively (the law
modules it splices, the layout they declare, the engine helpers), parents' ``__init__`` included
(:func:`kernel_sources`). Editing any of these gives a new kernel; editing a module the kernel does not
import (the command line, say) leaves it cached. numba's ``cache=True`` then works as for any module.
Files go to ``$AGGLO_CACHE_DIR`` (default ``~/.cache/agglo``), written atomically.
"""
import ast
import builtins
import hashlib
import importlib.util
import os
import pathlib
import symtable
import sys
import tempfile

from .contact import REGISTRY, SLOTS, selection_key, validate_selection
from .errors import InputError
from .io import atomic_path

_PKG = pathlib.Path(__file__).resolve().parent
BOUND = "BOUND_BY_GENERATOR"          # the marker module of a template's declared names
_MODULES = {}


class TemplateError(ValueError):
    """A template's declared names and the generator's bindings disagree."""


def cache_root():
    """Where agglo caches (kernels, the OpenFOAM plugin): ``$AGGLO_CACHE_DIR``, default ``~/.cache/agglo``."""
    return pathlib.Path(os.environ.get("AGGLO_CACHE_DIR") or pathlib.Path.home() / ".cache" / "agglo")


def cache_dir():
    """:func:`cache_root`, made and found writable, else :func:`private_temp_folder` (a read-only home)."""
    d = cache_root()
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / ".w"
        probe.write_text("")
        probe.unlink()
        return d
    except OSError:                      # read-only home: a per-user temporary folder still caches
        return private_temp_folder()


def private_temp_folder():
    """``$TMPDIR/agglo-UID``, made 0700 if new. The kernels in it are imported: one that another user owns,
    or that others can write, would run their code, so it is refused (one line naming it)."""
    import stat
    d = pathlib.Path(tempfile.gettempdir()) / f"agglo-{os.getuid()}"
    try:
        d.mkdir(mode=0o700)
    except FileExistsError:
        pass
    except OSError as e:
        raise InputError(f"cannot make the cache folder {d} ({e.strerror}); set AGGLO_CACHE_DIR to a folder "
                         "of yours") from None
    st = os.lstat(d)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022:
        raise InputError(f"the cache folder {d} (the home's cannot be written) is not a folder of yours that only "
                         "you can write; set AGGLO_CACHE_DIR to a folder of yours")
    return d


def _scope_names(table, used, bound):
    for sym in table.get_symbols():
        if sym.is_referenced() and (sym.is_global() or table.get_type() == "module"):
            used.add(sym.get_name())
        if table.get_type() == "module" and (sym.is_assigned() or sym.is_imported()):
            bound.add(sym.get_name())
    for child in table.get_children():
        _scope_names(child, used, bound)


def template_text(name, bindings, root=_PKG):
    """The text of template ``name`` (templates/NAME.py) without its ``BOUND_BY_GENERATOR`` import, after
    checking its declared names against ``bindings`` (the names the generator binds for it)."""
    path = root / "templates" / f"{name}.py"
    src = path.read_text()
    tree = ast.parse(src, str(path))
    marks = [n for n in tree.body if isinstance(n, ast.ImportFrom) and n.module == BOUND]
    declared = {a.asname or a.name for m in marks for a in m.names}
    used, bound = set(), set()
    _scope_names(symtable.symtable(src, str(path), "exec"), used, bound)
    problems = []
    free = sorted(used - bound - set(dir(builtins)))
    if free:
        problems.append(f"uses {', '.join(free)} without declaring them (import them from {BOUND})")
    unused = sorted(declared - used)
    if unused:
        problems.append(f"declares {', '.join(unused)} but never uses them")
    missing = sorted(declared - set(bindings))
    if missing:
        problems.append(f"declares {', '.join(missing)}, which the generator does not bind")
    extra = sorted(set(bindings) - declared)
    if extra:
        problems.append(f"does not declare {', '.join(extra)}, which the generator binds")
    if problems:
        raise TemplateError(f"template {path.name}: " + "; ".join(problems))
    lines = src.splitlines()
    for m in sorted(marks, key=lambda m: -m.lineno):
        del lines[m.lineno - 1:m.end_lineno]
    return "\n".join(lines) + "\n"


def module_source(engine, sel, constants, functions=None, inline=False, root=_PKG, law=True):
    """The text of a kernel module. ``inline``: bind :func:`agglo.jit.inlined` copies of the large slot
    functions (:func:`agglo.jit.hot_large`) and of the composed law, so numba inlines them into the kernel.
    ``law`` False: the module has no law of its own (it calls one through the ``functions`` it binds:
    the many-body step, through the contact passes of its selection)."""
    lines = ["# generated by agglo.kernels -- do not edit",
             f"# engine {engine}, selection {sel}, {constants}, inline {inline}"]
    if inline and law:
        lines.append("from agglo.jit import inlined")
    for slot in SLOTS if law else ():    # the five sub-models, bound under their slot names (templates/law.py)
        fn = REGISTRY[slot][sel[slot]]
        if inline and getattr(fn, "large_helper", False):
            lines += [f"from {fn.__module__} import {fn.__name__}", f"{slot} = inlined({fn.__name__})"]
        else:
            lines.append(f"from {fn.__module__} import {fn.__name__} as {slot}")
    for alias, fn in sorted((functions or {}).items()):
        lines.append(f"from {fn.__module__} import {fn.__name__} as {alias}")
    lines += [f"{k} = {v!r}" for k, v in sorted(constants.items())]
    text = ""
    if law:
        text = template_text("law", SLOTS, root) + ("law = inlined(law)\n" if inline else "") + "\n\n"
    eng = template_text(engine, set(constants) | set(functions or ()) | ({"law"} if law else set()), root)
    return "\n".join(lines) + "\n\n" + text + eng


PACKAGES = ("agglo", "criteria", "coupling")     # the distribution's packages, side by side


def _module_file(module, root):
    """The file of module ``module`` (dotted) of one of our PACKAGES, with the agglo package folder at
    ``root`` (the others beside it), or None."""
    parts = module.split(".")
    if parts[0] not in PACKAGES:
        return None
    base = root.parent.joinpath(*parts) if parts[0] != "agglo" else root.joinpath(*parts[1:])
    for f in (base.with_suffix(".py"), base / "__init__.py"):
        if f.is_file():
            return f
    return None


def kernel_sources(src, root=_PKG, package="agglo"):
    """The source files a kernel module of text ``src`` (in ``package``, for its relative imports) is built
    from: every module of our PACKAGES it imports, transitively, with the ``__init__`` of each package on
    the way, and the generator itself."""
    seen = {root / "kernels.py"}
    todo = [(f"{package}._kernel", src)]
    while todo:
        name, text = todo.pop()
        pkg = name.rsplit(".", 1)[0]
        wanted = []
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Import):
                wanted += [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    up = pkg.split(".")
                    base = ".".join(up[:len(up) - node.level + 1])
                    mod = f"{base}.{node.module}" if node.module else base
                else:
                    mod = node.module or ""
                wanted.append(mod)
                wanted += [f"{mod}.{a.name}" for a in node.names]      # "from pkg import submodule"
        for mod in wanted:
            parts = mod.split(".")
            for k in range(1, len(parts) + 1):       # the module and every package above it
                f = _module_file(".".join(parts[:k]), root)
                if f is not None and f not in seen:
                    seen.add(f)
                    sub = ".".join(parts[:k]) + (".__init__" if f.name == "__init__.py" else "")
                    todo.append((sub, f.read_text()))
    return sorted(seen)


def kernel_key(src, root=_PKG, package="agglo"):
    """Hash of a kernel module's text and of the sources it is built from (:func:`kernel_sources`)."""
    h = hashlib.sha256(src.encode())
    for f in kernel_sources(src, root, package):
        h.update(f.relative_to(root.parent).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def _import_cached(name, src, package=None):
    """Write ``src`` to the cache folder as ``name``.py (atomically, if not there already) and import it (as
    a submodule of ``package`` if given, so its relative imports resolve)."""
    path = cache_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != src:
        with atomic_path(path) as tmp:          # (the mode follows the umask, as numba's own cache files)
            with open(tmp, "w") as f:
                f.write(src)
    full = f"{package}.{name}" if package else name
    spec = importlib.util.spec_from_file_location(full, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[full] = mod
    spec.loader.exec_module(mod)
    return mod


def load_module(name):
    """A copy of module ``name`` (dotted, one of our PACKAGES) imported from the cache folder under a name
    that carries the hash of its text and of every source it imports (:func:`kernel_key`), for modules whose
    numba-cached functions compile in helpers of other modules. numba checks a cached function only against
    its own file; the copy's file changes whenever any of those sources does, so its cache is never stale.
    Use the copy's functions (``load_module(__name__).f``); loaded once per process."""
    if name not in _MODULES:
        src = pathlib.Path(importlib.util.find_spec(name).origin).read_text()
        package = name.rsplit(".", 1)[0]
        key = kernel_key(src, package=package)
        _MODULES[name] = _import_cached(f"agglo_module_{name.replace('.', '_')}_{key}", src, package)
    return _MODULES[name]


def generate(engine, sel, functions=None, interpreted=False, inline=False, law=True, **constants):
    """Import (generating if needed) the kernel module of ``engine`` for slot selection ``sel``;
    ``functions`` binds extra helpers by name (the flow of a scene, the contact passes); ``inline``, ``law``:
    see :func:`module_source` (the many-body engine's contact passes are inlined; the pair kernels call the
    law). ``interpreted``: the same text with
    ``njit`` bound to :func:`agglo.jit.interpreted_njit`, a module of plain Python that needs no numba (the
    engine's template must take ``njit`` from agglo.jit, and no ``prange``)."""
    validate_selection(sel)
    fkey = tuple(sorted((a, f.__module__ + "." + f.__name__) for a, f in (functions or {}).items()))
    key = (engine, selection_key(sel), tuple(sorted(constants.items())), fkey, interpreted, inline, law)
    if key in _MODULES:
        return _MODULES[key]
    src = module_source(engine, sel, constants, functions, inline, law=law)
    if interpreted:
        numba_line = "from agglo.jit import njit\n"
        if src.count(numba_line) != 1 or "prange" in src:
            raise TemplateError(f"template {engine}.py: an interpreted kernel needs one {numba_line.strip()!r} "
                                "and no prange")
        src = src.replace(numba_line, "from agglo.jit import interpreted_njit as njit\n")
    mod = _import_cached(f"agglo_kernel_{engine}{'_py' if interpreted else ''}_{kernel_key(src)}", src)
    _MODULES[key] = mod
    return mod
