"""The kernel generator: templates' declared names are checked, the cache key covers only a kernel's sources,
and the contact layout assembled from the laws' declarations is a partition of each array."""
import pathlib
import shutil

import pytest

from agglo.contact import DEFAULT_SELECTION
from agglo.contact import layout as L
from agglo.kernels import _PKG, TemplateError, kernel_key, kernel_sources, module_source, template_text

MANY = dict(HAS_WALLS=True, HAS_GRAVITY=False, HAS_DRAG=True, HAS_BROWNIAN=False, FINITE_RE=False, HAS_BODY=True)


def plant(tmp_path, text):
    (tmp_path / "templates").mkdir(exist_ok=True)
    (tmp_path / "templates" / "bad.py").write_text(text)
    return tmp_path


GOOD = "from BOUND_BY_GENERATOR import K, law\n\n\ndef f(x):\n    return law(x) * K\n"


def test_a_planted_template_is_checked(tmp_path):
    root = plant(tmp_path, GOOD)
    assert "BOUND_BY_GENERATOR" not in template_text("bad", {"K", "law"}, root)      # the marker import is gone
    with pytest.raises(TemplateError, match=r"bad.py: uses Q without declaring"):
        template_text("bad", {"K", "law"}, plant(tmp_path, GOOD.replace("* K", "* K * Q")))
    with pytest.raises(TemplateError, match=r"declares Z but never uses"):
        template_text("bad", {"K", "law", "Z"}, plant(tmp_path, GOOD.replace("K, law", "K, Z, law")))
    with pytest.raises(TemplateError, match=r"declares K, which the generator does not bind"):
        template_text("bad", {"law"}, plant(tmp_path, GOOD))
    with pytest.raises(TemplateError, match=r"does not declare HAS_X, which the generator binds"):
        template_text("bad", {"K", "law", "HAS_X"}, plant(tmp_path, GOOD))


def step_functions():
    """The step's bindings (agglo.engine.step_functions) with the contact passes of the default models."""
    from agglo.engine import step_functions
    from agglo.kernels import generate
    return step_functions(generate("contacts", DEFAULT_SELECTION, inline=True))


def many_source(**kw):
    return module_source("many", DEFAULT_SELECTION, MANY, step_functions(), inline=True, law=False, **kw)


def test_the_shipped_templates_pass_and_a_missing_binding_is_refused():
    src = many_source()
    assert "from BOUND_BY_GENERATOR" not in src and "def advance(" in src
    assert "def law(" not in src and "def pair_pass(" not in src        # the contact passes are imported
    contacts = module_source("contacts", DEFAULT_SELECTION, {}, inline=True)
    assert "def law(" in contacts and "def pair_pass(" in contacts and "HAS_WALLS" not in contacts
    module_source("pair", DEFAULT_SELECTION, dict(IS_WALL=False))
    with pytest.raises(TemplateError, match="HAS_WALLS, which the generator does not bind"):
        module_source("many", DEFAULT_SELECTION, {k: v for k, v in MANY.items() if k != "HAS_WALLS"},
                      step_functions(), law=False)
    with pytest.raises(TemplateError, match="does not declare law"):       # the step has no law of its own
        module_source("many", DEFAULT_SELECTION, MANY, step_functions())


def test_the_many_body_kernel_alone_binds_inlined_copies_of_the_large_helpers():
    """The many-body kernel's contact passes bind agglo.jit.inlined copies of the large slot functions and of
    the law; the pair kernel calls them; numba splices a copy's body into its caller and leaves the helper itself a call
    (its typed IR shows the call)."""
    import numpy as np

    from agglo.contact.jkr import normal_jkr
    from agglo.jit import inlined, njit
    many = module_source("contacts", DEFAULT_SELECTION, {}, inline=True)
    for line in ("normal = inlined(normal_jkr)", "sliding = inlined(sliding_spring)",
                 "rolling = inlined(rolling_spring)", "law = inlined(law)"):
        assert line in many
    assert "from agglo.contact.damping import damping_viscous as damping" in many     # small: left a call
    assert "= inlined(" not in module_source("pair", DEFAULT_SELECTION, dict(IS_WALL=False))
    copy = inlined(normal_jkr)
    assert copy is inlined(normal_jkr) and copy is not normal_jkr and copy.__doc__ == normal_jkr.__doc__

    def caller(f):
        return njit(lambda p, h, g: f(p, h, 1e-9, g))
    p, h, g = np.zeros(L.NP), np.zeros(L.NH), np.zeros(L.NG)
    p[L.P_R], p[L.P_EEFF], p[L.P_C], p[L.P_K2] = 1e-6, 1e9, 1.0, 1.0
    called, spliced = caller(normal_jkr), caller(copy)
    assert called(p, h, g.copy()) == spliced(p, h, g.copy())
    typed = lambda k: str(k.overloads[k.signatures[0]].type_annotation)
    assert "normal_jkr" in typed(called) and "normal_jkr" not in typed(spliced)


def test_each_function_gets_its_own_inlined_copy_even_after_the_last_is_freed():
    """``@inlined`` drops the original function; a later function may then be made at the freed address
    (the same id): it must still get a copy of its own code, not the earlier copy (each contact-pass
    module's evaluate, with its own globals: its law). So the original is kept alive."""
    import gc
    import weakref

    from agglo.jit import inlined
    f = eval("lambda: 7")
    copy, original = inlined(f), weakref.ref(f)
    del f
    gc.collect()
    assert original() is not None and copy() == 7
    from agglo.kernels import generate
    one = generate("contacts", DEFAULT_SELECTION, inline=True)
    other = generate("contacts", dict(DEFAULT_SELECTION, rolling="none"), inline=True)
    assert one.evaluate.__globals__ is vars(one) and other.evaluate.__globals__ is vars(other)


def test_cache_key_covers_only_the_kernel_sources(tmp_path):
    src = module_source("contacts", DEFAULT_SELECTION, {}, inline=True)
    many = many_source()
    root = tmp_path / "agglo"
    shutil.copytree(_PKG, root, ignore=shutil.ignore_patterns("__pycache__"))
    names = {f.relative_to(root).as_posix() for f in kernel_sources(src, root)}
    assert {"kernels.py", "contact/sliding.py", "contact/layout.py", "contact/__init__.py", "__init__.py",
            "partition.py", "state.py"} <= names
    assert "walls.py" in {f.relative_to(root).as_posix() for f in kernel_sources(many, root)} - names
    assert not names & {"cli.py", "scene.py", "run.py", "engine.py", "report.py"}
    key = kernel_key(src, root)
    assert key == kernel_key(src, _PKG)
    with open(root / "cli.py", "a") as f:           # an unrelated module: the same kernel
        f.write("\n# edited\n")
    assert kernel_key(src, root) == key
    with open(root / "contact" / "sliding.py", "a") as f:       # a law the kernel splices: a new kernel
        f.write("\n# edited\n")
    assert kernel_key(src, root) != key
    many_key = kernel_key(many, _PKG)
    assert kernel_key(many.replace("HAS_WALLS = True", "HAS_WALLS = False"), _PKG) != many_key
    # the step imports the contact passes from the module named by their key: new passes, a new step
    assert step_functions()["pair_pass"].__module__.endswith(kernel_key(src, _PKG)) and kernel_key(src, _PKG) in many


def test_layout_is_a_partition_of_each_array():
    for pre, size in (("P", L.NP), ("H", L.NH), ("G", L.NG)):
        used = sorted((i, w) for i, w in L.SLOTS[pre].values())
        covered = [k for i, w in used for k in range(i, i + w)]
        assert covered == list(range(size)), pre           # every slot once, no gap, no overlap
        for name, (i, _) in L.SLOTS[pre].items():
            assert getattr(L, f"{pre}_{name}") == i
    assert L.H_BOND == 0 and L.OWNERS["G_FCRIT"][0] == "normal"
    with pytest.raises(RuntimeError, match="frozen"):
        L.declare("late", params=("X",))


def decorated(tree, name):
    """Top-level functions of a module's AST whose decorator is ``name`` or a call ``name(...)``."""
    import ast
    def is_(d):
        return (isinstance(d, ast.Name) and d.id == name) or (isinstance(d, ast.Call) and isinstance(d.func, ast.Name)
                                                               and d.func.id == name)
    return [n for n in tree.body if isinstance(n, ast.FunctionDef) and any(is_(d) for d in n.decorator_list)]


def cross_module_names(path):
    """(function, names) of each numba-cached (``@njit(cache=True)``) function of a module that reads a name
    imported from another module (the contact layout ``L``, another module's helper or constant); math,
    numpy and numba are not counted."""
    import ast
    tree = ast.parse(path.read_text())
    imported = set()
    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            imported |= {(a.asname or a.name).split(".")[0] for a in node.names}
    imported -= {"math", "np", "numba", "njit", "prange", "hot"}
    out = []
    for node in decorated(tree, "njit"):
        names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} & imported
        if names:
            out.append((node.name, sorted(names)))
    return out


def test_cached_engine_functions_read_only_their_own_module(tmp_path):
    """numba checks a cached function only against its own file: one that read the slot indices of the layout
    (assembled from every law's declarations) or inlined another module's helper would load code compiled
    for older sources. So the cached functions of the three packages use only their own module (the helpers
    are ``@hot``, compiled into each kernel, which is cached under a key covering all its sources), except in
    the two modules that are run only through a copy keyed by all their sources (agglo.kernels.load_module)."""
    files = sorted(_PKG.glob("*.py")) + sorted((_PKG / "contact").glob("*.py")) + \
        sorted((_PKG.parent / "criteria").glob("*.py")) + sorted((_PKG.parent / "coupling").glob("*.py"))
    offenders = {f.name for f in files if cross_module_names(f)}
    # these two are run only through their copy (agglo.kernels.load_module), keyed by all their sources
    assert offenders == {"collisions_kernel.py", "track.py"}
    text = (_PKG.parent / "criteria" / "collisions.py").read_text()
    assert 'load_module("criteria.collisions_kernel")' in text and "collisions_kernel import" not in text
    assert "kernels._track(" in (_PKG.parent / "coupling" / "track.py").read_text()
    planted = "from . import layout as L\nfrom ..jit import njit\n\n\n@njit(cache=True)\ndef f(p):\n    return p[L.P_R]\n"
    probe = tmp_path / "probe.py"
    probe.write_text(planted)
    assert cross_module_names(probe) == [("f", ["L"])]          # the check sees a planted offender
    probe.write_text(planted.replace("@njit(cache=True)\n", "@hot\n"))
    assert cross_module_names(probe) == []


def test_hot_helpers_are_plain_functions_with_no_cache_of_their_own():
    """Every ``@hot`` function of the engine and of the criterion is the plain Python function (callable
    without numba: a single collision or decision runs as Python) and, once numba is loaded, is registered
    for numba code: compiling a caller that uses one works, and gives what Python gives."""
    import ast
    import importlib
    import types
    import numpy as np
    files = sorted(_PKG.glob("*.py")) + sorted((_PKG / "contact").glob("*.py")) + \
        sorted((_PKG.parent / "criteria").glob("*.py"))
    seen = 0
    for f in files:
        if "@hot" not in f.read_text():
            continue
        tree = ast.parse(f.read_text())
        rel = f.relative_to(_PKG.parent).with_suffix("")
        mod = importlib.import_module(".".join(rel.parts))
        for node in decorated(tree, "hot"):
            fn = getattr(mod, node.name)
            assert isinstance(fn, types.FunctionType), (f.name, node.name)
            seen += 1
    assert seen > 40
    from agglo.contact.params import jkr_scales
    from agglo.jit import njit
    call = njit(lambda R: jkr_scales(R, 1e10, 0.015))
    assert np.allclose(call(2.5e-6), jkr_scales(2.5e-6, 1e10, 0.015), rtol=1e-14, atol=0)


def test_an_interpreted_kernel_is_the_same_text_with_njit_a_no_op(tmp_path):
    """generate(..., interpreted=True): the pair template's text, njit bound to agglo.jit.interpreted_njit;
    a template with prange is refused (the interpreted stand-in has no prange)."""
    from agglo.kernels import generate
    py = generate("pair", DEFAULT_SELECTION, interpreted=True, IS_WALL=False)
    nb = generate("pair", DEFAULT_SELECTION, IS_WALL=False)
    assert py.run.__module__ != nb.run.__module__ and not hasattr(py.run, "signatures")
    assert hasattr(nb.run, "signatures")
    with pytest.raises(TemplateError, match="interpreted kernel needs"):
        generate("contacts", DEFAULT_SELECTION, interpreted=True)


def test_a_loaded_module_copy_is_keyed_by_every_source_it_compiles_in(tmp_path):
    """agglo.kernels.load_module: the criterion-collision kernels (criteria/collisions_kernel.py) compile in
    criteria.kernel's helpers, so their copy's key changes when criteria/kernel.py does (numba alone would
    keep loading the stale cache of the unchanged file), and not when an unrelated module does."""
    from agglo.kernels import cache_dir, load_module
    root = tmp_path / "agglo"
    for pkg in ("agglo", "criteria", "coupling"):
        shutil.copytree(_PKG.parent / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    src = (tmp_path / "criteria" / "collisions_kernel.py").read_text()
    names = {f.relative_to(tmp_path).as_posix() for f in kernel_sources(src, root, "criteria")}
    assert {"criteria/kernel.py", "criteria/__init__.py", "agglo/fluid.py", "agglo/jit.py"} <= names
    assert not names & {"agglo/cli.py", "agglo/run.py", "coupling/track.py"}
    key = kernel_key(src, root, "criteria")
    with open(tmp_path / "agglo" / "cli.py", "a") as f:
        f.write("\n# edited\n")
    assert kernel_key(src, root, "criteria") == key
    with open(tmp_path / "criteria" / "kernel.py", "a") as f:
        f.write("\n# edited\n")
    assert kernel_key(src, root, "criteria") != key
    K = load_module("criteria.collisions_kernel")
    import criteria.collisions_kernel as orig
    assert K is load_module("criteria.collisions_kernel") and K is not orig and K.NCOUNT == orig.NCOUNT
    assert pathlib.Path(K.__file__).parent == cache_dir() and kernel_key(
        pathlib.Path(orig.__file__).read_text(), package="criteria") in pathlib.Path(K.__file__).name


STORE_THROUGH_FIELD = r"\b[A-Z]\w*\.[A-Za-z_]\w*\[[^\]\n]*\]\s*[-+*/]?=(?!=)"


def test_parallel_kernels_store_only_through_locals():
    """Inside a prange body numba 0.68.1 lost stores made through a namedtuple's field (a loop zeroing
    ``p.a[i, k]`` over a (1000, 3) array of ones left it all ones) while the same store through a local taken
    first (``a = p.a``) landed, as checked here. So the parallel kernels take every container field into a
    local first, and their sources (the many-body template, the neighbour search, the tracker) must hold no
    store of the first form; the pattern is checked to find planted ones and to pass reads."""
    import importlib.resources
    import inspect
    import re
    from collections import namedtuple

    import numpy as np
    from numba import njit, prange

    import agglo.partition
    import coupling.track

    Box = namedtuple("Box", "a")

    @njit(parallel=True)
    def zero_through_local(p):
        a = p.a
        for i in prange(a.shape[0]):
            for k in range(3):
                a[i, k] = 0.0

    box = Box(np.ones((1000, 3)))
    zero_through_local(box)
    assert not box.a.any()
    sources = {f"templates/{t}": (importlib.resources.files("agglo") / "templates" / t).read_text()
               for t in ("many.py", "contacts.py")}
    sources.update({"partition.py": inspect.getsource(agglo.partition), "track.py": inspect.getsource(coupling.track)})
    for name, src in sources.items():
        code = [line.split("#")[0] for line in src.splitlines()]
        hits = [line for line in code if re.search(STORE_THROUGH_FIELD, line)]
        assert not hits, (name, hits)
    assert re.search(STORE_THROUGH_FIELD, "                P.F[i, k] += f[k]")
    assert re.search(STORE_THROUGH_FIELD, "    C.bond[q] = True")
    assert not re.search(STORE_THROUGH_FIELD, "    x, F = P.x, P.F") and not re.search(STORE_THROUGH_FIELD, "if P.a[i] == 0:")



def one_d_stores_through_unpacked_names(src):
    """(function, name, line) of each 1-D subscript store inside a prange loop of ``src`` to a name that the
    function bound in a tuple assignment of several container fields (``a, b = C.a, C.b``)."""
    import ast
    hits = []
    for fn in ast.walk(ast.parse(src)):
        if not isinstance(fn, ast.FunctionDef):
            continue
        unpacked = set()
        for node in ast.walk(fn):
            if (isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Tuple)
                    and isinstance(node.value, ast.Tuple)
                    and all(isinstance(e, ast.Attribute) for e in node.value.elts)):
                unpacked |= {e.id for e in node.targets[0].elts if isinstance(e, ast.Name)}
        for loop in ast.walk(fn):
            if not (isinstance(loop, ast.For) and isinstance(loop.iter, ast.Call)
                    and getattr(loop.iter.func, "id", "") == "prange"):
                continue
            for node in ast.walk(loop):
                targets = node.targets if isinstance(node, ast.Assign) else \
                    [node.target] if isinstance(node, ast.AugAssign) else []
                for t in targets:
                    for sub in ast.walk(t):
                        if (isinstance(sub, ast.Subscript) and isinstance(sub.value, ast.Name)
                                and sub.value.id in unpacked and not isinstance(sub.slice, ast.Tuple)):
                            hits.append((fn.name, sub.value.id, node.lineno))
    return hits


def test_parallel_kernels_bind_alone_each_1d_array_they_store():
    """numba 0.68.1 also lost 1-D stores inside a prange to a local taken in a tuple assignment of four or
    more container fields (``a, b, c, n = C.a, C.b, C.c, C.n``, then ``n[i] = ...`` in the prange: every
    store lost, with four, five or all the fields; with two or three, or with ``n = C.n`` alone, they landed;
    2-D stores ``x[i, k]`` landed either way; ``python benchmarks/numba_lost_stores.py`` shows it). So a 1-D array that a parallel kernel writes is bound alone
    (or is an argument): checked in the sources, the check shown to find a planted store, and the form the
    kernels use shown to land."""
    import importlib.resources
    import inspect
    from collections import namedtuple

    import numpy as np
    from numba import njit, prange

    import agglo.partition
    import coupling.track

    Box = namedtuple("Box", "a b c n")

    @njit(parallel=True)
    def count_alone(box):
        a, b, c = box.a, box.b, box.c
        n = box.n
        for i in prange(n.shape[0]):
            n[i] = a[i] + b[i] + c[i]

    box = Box(np.ones(100, np.int64), np.ones(100, np.int64), np.ones(100, np.int64), np.zeros(100, np.int64))
    count_alone(box)
    assert (box.n == 3).all()
    sources = {f"templates/{t}": (importlib.resources.files("agglo") / "templates" / t).read_text()
               for t in ("many.py", "contacts.py")}
    sources.update({"partition.py": inspect.getsource(agglo.partition), "track.py": inspect.getsource(coupling.track)})
    for name, src in sources.items():
        assert not one_d_stores_through_unpacked_names(src), (name, one_d_stores_through_unpacked_names(src))
    planted = ("def k(C):\n    a, n = C.a, C.n\n    for i in prange(3):\n        n[i] = a[i]\n"
               "        a[i, 0] = 1.0\n")
    assert one_d_stores_through_unpacked_names(planted) == [("k", "n", 4)]