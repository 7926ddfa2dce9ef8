"""The package's arrows: no import cycle inside ``raycaster``, and the measurement
tooling never loaded by ``import raycaster`` (the core never loading the viewer or GL
is checked in test_cli.py)."""
import ast
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PACKAGE = os.path.join(os.path.dirname(HERE), "raycaster")

#: Cycles known to be there and being removed elsewhere (the fused mesh path is being
#: rewritten as compiled kernels): each an unordered pair of modules. Nothing else may
#: form a cycle.
KNOWN_CYCLES = {frozenset({"raycaster.render", "raycaster.fastpath"})}

def modules(root: str = PACKAGE) -> dict[str, str]:
    """Dotted module name -> file, for every .py file under the package."""
    out = {}
    base = os.path.dirname(root)
    for folder, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                parts = os.path.relpath(path, base)[:-3].split(os.sep)
                if parts[-1] == "__init__":
                    parts = parts[:-1]
                out[".".join(parts)] = path
    return out


def import_graph(mods: dict[str, str]) -> dict[str, set[str]]:
    """module -> the package's modules it imports, at module level or inside a
    function (``import a.b``, ``from a import b``, ``from .b import c``, ``from . import b``).
    ``from p import name`` is an edge to ``p.name`` where that is a module, else to ``p``."""
    graph = {m: set() for m in mods}
    for mod, path in mods.items():
        package = mod if path.endswith("__init__.py") else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(open(path).read(), path)):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - node.level + 1]
                    where = ".".join(base + ([node.module] if node.module else []))
                else:
                    where = node.module
                targets = [f"{where}.{a.name}" if f"{where}.{a.name}" in mods else where for a in node.names]
            else:
                continue
            graph[mod].update(t for t in targets if t in mods and t != mod)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_function_level_and_relative_imports(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .a import f\n")
    (pkg / "a.py").write_text("def f():\n    from .sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("from .. import a\nimport pkg.sub\n")
    graph = import_graph(modules(str(pkg)))
    assert graph == {"pkg": {"pkg.a"}, "pkg.a": {"pkg.sub.b"}, "pkg.sub": set(), "pkg.sub.b": {"pkg.a", "pkg.sub"}}
    assert cycles(graph) == [["pkg.a", "pkg.sub.b"]]


def test_no_import_cycle_inside_the_package():
    graph = import_graph(modules())
    assert "raycaster.cli" in graph and "raycaster.tools.bench" in graph["raycaster.cli"]
    for a, b in KNOWN_CYCLES:
        if b not in graph.get(a, ()) or a not in graph.get(b, ()):
            continue
        graph[a].discard(b)  # the known pair: one direction left out, so only it is excused
    assert cycles(graph) == []


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)


def test_import_raycaster_does_not_load_the_tools():
    code = ("import sys, raycaster, raycaster.cli\n"
            "[getattr(raycaster, name) for name in raycaster.__all__]\n"
            "raycaster.cli.build_parser()\n"
            "print(sorted(m for m in sys.modules if m == 'raycaster.tools' or m.startswith('raycaster.tools.')))\n")
    r = run_python(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_import_raycaster_is_lazy_and_its_names_stay_what_they_are():
    code = ("import sys, raycaster\n"
            "print('numpy' in sys.modules)\n"
            "from raycaster.render import View\n"  # the submodule shares the function's name
            "import raycaster.progressive\n"
            "print(raycaster.render.__module__, raycaster.render.__name__, raycaster.View is View)\n"
            "print(sorted(raycaster.__all__) == sorted(n for n in dir(raycaster) if n in raycaster.__all__))\n")
    r = run_python(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:3] == ["False", "raycaster.render render True", "True"]


#: the modules outside ``raycaster/kernels/`` that the kernels may import
KERNEL_IMPORTS_ALLOWED = {"raycaster.embree"}
#: the longest function allowed in ``raycaster/kernels/``, in lines (the docstring counted)
KERNEL_FUNCTION_LINES = 120


def test_the_kernels_import_only_kernels_and_embree():
    """``raycaster/kernels/`` is a closed boundary: what compiled code reads comes in as
    flat records, never by importing the rest of the core."""
    graph = import_graph(modules())
    kernels = {m for m in graph if m == "raycaster.kernels" or m.startswith("raycaster.kernels.")}
    assert "raycaster.kernels.tile" in kernels and "raycaster.kernels.records" in kernels
    outside = {(m, t) for m in kernels for t in graph[m] if t not in kernels and t not in KERNEL_IMPORTS_ALLOWED}
    assert outside == set()


def function_lengths(path: str) -> dict[str, int]:
    """The lines of every function (and method) of a module, nested ones included."""
    tree = ast.parse(open(path).read(), path)
    return {f"{node.name}:{node.lineno}": node.end_lineno - node.lineno + 1 for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))}


def test_the_length_rule_sees_a_long_function(tmp_path):
    (tmp_path / "long.py").write_text("def f():\n" + "    x = 1\n" * 130 + "\n\ndef g():\n    pass\n")
    assert function_lengths(str(tmp_path / "long.py")) == {"f:1": 131, "g:134": 2}


def test_no_kernel_function_is_longer_than_the_rule():
    long = {}
    for mod, path in modules().items():
        if mod.startswith("raycaster.kernels"):
            long.update({f"{mod}.{name}": n for name, n in function_lengths(path).items()
                         if n > KERNEL_FUNCTION_LINES})
    assert long == {}


#: the one edge from the core into ``raycaster/tools/``: ``raycast bench`` loading the benchmark
CORE_TO_TOOLS_ALLOWED = {("raycaster.cli", "raycaster.tools.bench")}


def absolute_imports(path: str) -> set[str]:
    """The first part of every absolute import of a module (``import a.b``, ``from a import b``)."""
    out = set()
    for node in ast.walk(ast.parse(open(path).read(), path)):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module.split(".")[0])
    return out


def test_the_import_rules_see_an_import_of_the_tools_and_of_a_test_helper(tmp_path):
    pkg = tmp_path / "raycaster"
    (pkg / "tools").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "tools" / "__init__.py").write_text("")
    (pkg / "tools" / "oracle.py").write_text("")
    (pkg / "core.py").write_text("def f():\n    from .tools import oracle\n    import numpy_path\n")
    mods = modules(str(pkg))
    assert import_graph(mods)["raycaster.core"] == {"raycaster.tools.oracle"}
    assert absolute_imports(mods["raycaster.core"]) == {"numpy_path"}


def test_the_core_imports_neither_the_tools_nor_the_tests():
    """The core (``raycaster`` outside ``tools/``) never imports ``raycaster/tools/`` (but
    for the benchmark, from ``raycast bench``) nor a module of ``tests/``: the numpy oracle
    lives there, for the tests and the tools only."""
    mods = modules()
    graph = import_graph(mods)
    tools = {m for m in graph if m == "raycaster.tools" or m.startswith("raycaster.tools.")}
    assert "raycaster.tools.numpy_shapes" in tools and "raycaster.tools.numpy_scene" in tools
    core = set(graph) - tools
    into_tools = {(m, t) for m in core for t in graph[m] if t in tools}
    assert into_tools == CORE_TO_TOOLS_ALLOWED
    helpers = {f[:-3] for f in os.listdir(HERE) if f.endswith(".py")} | {"tests"}
    assert {"numpy_path", "walks", "conftest"} <= helpers
    assert {m: absolute_imports(mods[m]) & helpers for m in sorted(core)
            if absolute_imports(mods[m]) & helpers} == {}


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    """The modules ``start`` imports, directly or through others."""
    seen, todo = set(), [start]
    while todo:
        for t in graph[todo.pop()]:
            if t not in seen:
                seen.add(t)
                todo.append(t)
    return seen


def test_the_reference_tracer_stays_independent_of_the_numpy_oracle_and_the_kernels():
    graph = import_graph(modules())
    assert "raycaster.tools.numpy_shapes" in reachable(graph, "raycaster.tools.numpy_scene")
    shared = {m for m in reachable(graph, "raycaster.tools.reference")
              if m.startswith(("raycaster.tools.numpy_", "raycaster.kernels", "raycaster.embree"))}
    assert shared == set()


def test_the_numpy_tracing_is_not_in_the_core():
    """Scenes, shapes, runs of shapes and Embree's meshes hold no numpy tracing: the
    renderer traces through the kernels, and the numpy oracle is
    ``raycaster.tools.numpy_shapes`` and ``raycaster.tools.numpy_scene``."""
    import raycaster
    from raycaster import shading, shapearrays, shapes
    from raycaster.meshes import EmbreeMeshes
    from raycaster.scene import Scene

    assert [n for n in ("intersect", "occluded", "normals") if hasattr(Scene, n)] == []
    assert [n for n in ("intersect", "occluded") if hasattr(EmbreeMeshes, n)] == []
    assert not hasattr(shapearrays.ShapeRun, "normals")
    kinds = [c for c in vars(shapes).values() if isinstance(c, type) and issubclass(c, shapes.Shape)]
    assert shapes.Sphere in kinds and shapes.Transformed in kinds
    assert [c.__name__ for c in kinds if hasattr(c, "intersect") or hasattr(c, "normal")] == []
    assert [n for n in ("id_colors", "shadow_offset") if hasattr(shading, n)] == []
    assert "Hits" not in raycaster.__all__


def test_the_numpy_oracle_covers_every_shape_of_the_core():
    """Every shape class of the core has its numpy intersection and normal, so that a kind
    added to the core without its oracle fails here."""
    from raycaster import shapes
    from raycaster.tools import numpy_shapes

    kinds = [c for c in vars(shapes).values() if isinstance(c, type) and issubclass(c, shapes.Shape)
             and c is not shapes.Shape]
    assert len(kinds) == 9
    assert [c.__name__ for c in kinds if c not in numpy_shapes._INTERSECT or c not in numpy_shapes._NORMAL] == []


def test_importing_the_renderer_does_not_load_the_numpy_oracle():
    code = ("import sys\n"
            "import raycaster.scene, raycaster.render, raycaster.progressive, raycaster.tracer, raycaster.scenefile\n"
            "import raycaster.shapes, raycaster.shapearrays, raycaster.meshes, raycaster.shading\n"
            "print(sorted(m for m in sys.modules\n"
            "             if m.startswith('raycaster.tools') or m in ('numpy_path', 'walks')))\n")
    r = run_python(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
