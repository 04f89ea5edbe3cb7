"""The ``lfd/`` source files a job imports: the ``code=`` inputs of its Snakemake rule.

A rule's code inputs are the import closure of the stage function its shell command runs
(``python -m lfd <stage>``, or ``python -m lfd batch <stage>``, which runs the same function
per cell), found statically: every ``import`` / ``from ... import`` statement of the package's
files is read with :mod:`ast` (at module level and inside functions, relative imports resolved,
each package's ``__init__.py`` with the modules under it), transitively, keeping the files under
the package directory only. So an edit of any file a stage imports reruns its jobs, and an edit
of a file it does not import reruns nothing.

The closure of one job is

- the command line's own modules: ``lfd/__main__.py`` and ``lfd/cli.py`` with everything they
  import, except the stage modules ``lfd/cli.py`` imports lazily to dispatch a stage
  (``lfd.stages.*``); each rule adds its own stage instead;
- the stage function (``"lfd.stages.sculpt:align"``): the module-level imports of its module,
  the imports inside the function, and those of the module's functions and classes it refers to
  by name (transitively). Every other module reached counts as a whole (all its functions'
  imports), so what a stage might import is listed, not only what one run did;
- the task registry :mod:`lfd.tasks` finds its modules at run time: the package counts with every
  module in it (:data:`REGISTRY_PACKAGES`);
- for a job of one task, the lazy (function-level) imports of another task's world module
  (``lfd/sim/<task>.py``) are left out: a task's spec (``lfd/tasks/<task>.py``) imports its world
  only in its loaders, and a whiteboard job does not depend on the towel's world; a job of no
  task (the report, the MLflow set-up) depends on none.

Everything is parsed once per process (one DAG build). ``tests/test_code_inputs.py`` checks the
result against the modules each stage actually imports when run.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["JOBS", "ImportGraph", "job_code"]

#: The stage function each kind of job runs: ``kind -> (stage of python -m lfd, "module:function")``.
#: ``lfd/cli.py`` dispatches the stage to that function (checked by tests/test_code_inputs.py).
JOBS: dict[str, tuple[str, str]] = {
    "init-tracking": ("init-tracking", "lfd.stages.tracking_init:init_tracking"),
    "synth-sculpt": ("synth", "lfd.stages.sculpt:synth_sculpt"),
    "align": ("align", "lfd.stages.sculpt:align"),
    "table1": ("table1", "lfd.stages.sculpt:table1"),
    "aggregate-table1": ("aggregate", "lfd.stages.sculpt:aggregate_table1"),
    "fit-policy": ("fit-policy", "lfd.stages.sculpt_generalize:fit_policy_stage"),
    "generalize": ("generalize", "lfd.stages.sculpt_generalize:generalize"),
    "aggregate-generalize": ("aggregate", "lfd.stages.sculpt_aggregate:aggregate_generalize"),
    "synth-deformable": ("synth", "lfd.stages.deformable:synth_deformable"),
    "warp": ("warp", "lfd.stages.deformable:warp_stage"),
    "execute": ("execute", "lfd.stages.deformable:execute_stage"),
    "aggregate-deformable": ("aggregate", "lfd.stages.deformable_report:aggregate_deformable"),
    "report": ("report", "lfd.stages.report:report"),
}

#: Modules of ``python -m lfd`` itself, and the package whose lazy imports from lfd/cli.py are
#: the stage dispatch.
CLI_MODULES = ("lfd.__main__", "lfd.cli")
STAGES_PACKAGE = "lfd.stages"
#: Packages whose modules are found at run time (:func:`lfd.tasks.registry`), not by an import
#: statement: importing the package counts as importing each of its modules.
REGISTRY_PACKAGES = ("lfd.tasks",)
#: The task registry: the lazy imports of a task's spec (its world and teacher loaders) count for a
#: job of that task only; a job of no task (the report, the MLflow set-up) loads no world.
TASKS_PACKAGE = "lfd.tasks"


def _bodies(st: ast.AST) -> list[list[ast.stmt]]:
    """The statement lists nested in one statement (bodies, else and finally blocks, handlers, cases)."""
    out = [getattr(st, f) for f in ("body", "orelse", "finalbody") if isinstance(getattr(st, f, None), list)]
    out += [h.body for h in getattr(st, "handlers", ())]
    out += [c.body for c in getattr(st, "cases", ())]
    return out


@dataclass
class _Module:
    """Parsed imports of one source file."""

    name: str
    path: Path
    is_package: bool
    top: set[str] = field(default_factory=set)  # imported at module level (incl. class bodies)
    lazy: set[str] = field(default_factory=set)  # imported inside a function, anywhere in the file
    defs: dict[str, ast.AST] = field(default_factory=dict)  # module-level functions and classes


class ImportGraph:
    """Static import graph of one package directory (``root/<package>/**.py``).

    Parameters
    ----------
    root : path
        The directory holding the package directory (the repository).
    package : str
        The top-level package name; imports of other packages are ignored.
    """

    def __init__(self, root: str | Path, package: str = "lfd"):
        self.root = Path(root).resolve()
        self.package = package
        self._modules: dict[str, _Module | None] = {}
        self._paths: dict[str, Path | None] = {}
        self._defs: dict[tuple[str, str], tuple[set[str], set[str]]] = {}
        self.closures: dict[tuple, set[str]] = {}  # job_code's memo of the command line's closure

    # ----------------------------------------------------------------- parsing
    def path(self, name: str) -> Path | None:
        """Source file of module ``name`` (a package's ``__init__.py``), or None."""
        if name not in self._paths:
            self._paths[name] = None
            if name == self.package or name.startswith(self.package + "."):
                base = self.root.joinpath(*name.split("."))
                for p in (base / "__init__.py", base.with_suffix(".py")):
                    if p.is_file():
                        self._paths[name] = p
                        break
        return self._paths[name]

    def module(self, name: str) -> _Module | None:
        if name not in self._modules:
            self._modules[name] = self._parse(name)
        return self._modules[name]

    def _parse(self, name: str) -> _Module | None:
        p = self.path(name)
        if p is None:
            return None
        m = _Module(name, p, p.name == "__init__.py")
        tree = ast.parse(p.read_text(), filename=str(p))
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                m.defs[node.name] = node
        self._collect(tree.body, m, in_function=False)
        if name in REGISTRY_PACKAGES:  # registry() imports every module of the package by name
            m.lazy |= {f"{name}.{f.stem}" for f in p.parent.glob("*.py") if not f.stem.startswith("_")}
        return m

    def _collect(self, body: list[ast.stmt], m: _Module, in_function: bool) -> None:
        """Imports of a list of statements, into ``m.top`` or ``m.lazy`` (statements only: an
        import is a statement, so expressions are never walked)."""
        for st in body:
            if isinstance(st, (ast.Import, ast.ImportFrom)):
                (m.lazy if in_function else m.top).update(self._targets(st, m))
                continue
            lazy = in_function or isinstance(st, (ast.FunctionDef, ast.AsyncFunctionDef))
            for sub in _bodies(st):
                self._collect(sub, m, lazy)

    def imports_in(self, node: ast.AST, m: _Module) -> set[str]:
        """Modules of the package imported anywhere inside ``node`` (a function or class)."""
        out: set[str] = set()
        todo = [node]
        while todo:
            st = todo.pop()
            if isinstance(st, (ast.Import, ast.ImportFrom)):
                out |= self._targets(st, m)
            else:
                for sub in _bodies(st):
                    todo += sub
        return out

    def _targets(self, node: ast.Import | ast.ImportFrom, m: _Module) -> set[str]:
        """Modules of the package one import statement loads (parent packages included)."""
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            if node.level:
                pkg = m.name.split(".") if m.is_package else m.name.split(".")[:-1]
                if node.level - 1 > len(pkg) - 1:
                    raise ValueError(f"{m.path}:{node.lineno}: relative import beyond the top-level package")
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, node.module] if node.module else pkg)
            else:
                base = node.module or ""
            names = [base]
            # ``from pkg import sub``: a submodule when such a file exists, else an attribute
            names += [f"{base}.{a.name}" for a in node.names if a.name != "*" and self.path(f"{base}.{a.name}")]
        out: set[str] = set()
        for n in names:
            parts = n.split(".")
            for k in range(1, len(parts) + 1):
                sub = ".".join(parts[:k])
                if self.path(sub) is not None:
                    out.add(sub)
        return out

    # ----------------------------------------------------------------- closures
    def function_imports(self, module: str, function: str) -> set[str]:
        """What calling ``module.function`` imports directly: the module's parent packages, its
        module-level imports, the imports inside the function and inside the module's functions
        and classes it names (transitively). The module itself is not in the set."""
        m = self.module(module)
        if m is None:
            raise ValueError(f"no module {module!r} under {self.root / self.package}")
        if function not in m.defs:
            raise ValueError(f"module {module} ({m.path}) defines no function or class {function!r}")
        parts = module.split(".")
        out = set(m.top) | {".".join(parts[:k]) for k in range(1, len(parts))}
        todo, seen = [function], set()
        while todo:
            f = todo.pop()
            if f in seen:
                continue
            seen.add(f)
            imports, names = self._def(m, f)
            out |= imports
            todo += names
        return out - {module}

    def _def(self, m: _Module, name: str) -> tuple[set[str], set[str]]:
        """Imports inside a module-level function or class, and the module's other functions and
        classes it names."""
        key = (m.name, name)
        if key not in self._defs:
            node = m.defs[name]
            names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name) and n.id in m.defs}
            self._defs[key] = (self.imports_in(node, m), names - {name})
        return self._defs[key]

    def closure(
        self, start: set[str], skip_lazy=lambda importer, target: False, partial: set[str] = frozenset()
    ) -> set[str]:
        """Every module reached from ``start``, each as a whole (its module-level and lazy
        imports), leaving out the lazy imports for which ``skip_lazy(importer, target)`` holds.
        The ``partial`` modules are in the result without their imports, unless a module of the
        closure imports one of them (then it counts as a whole too)."""
        out = {n for n in partial if self.module(n) is not None}
        expanded: set[str] = set()
        todo = list(start)
        while todo:
            name = todo.pop()
            if name in expanded:
                continue
            m = self.module(name)
            if m is None:
                continue
            expanded.add(name)
            out.add(name)
            todo += m.top
            todo += [t for t in m.lazy if not skip_lazy(name, t)]
        return out

    def files(self, modules: set[str]) -> list[str]:
        """Sorted paths (relative to ``root``) of the modules' source files."""
        return sorted(str(self.path(n).relative_to(self.root)) for n in modules)


_GRAPHS: dict[Path, ImportGraph] = {}


def _graph(root: str | Path) -> ImportGraph:
    root = Path(root).resolve()
    if root not in _GRAPHS:
        _GRAPHS[root] = ImportGraph(root)
    return _GRAPHS[root]


def job_code(kind: str, root: str | Path, task: str | None = None, tasks: tuple[str, ...] = ()) -> list[str]:
    """The ``lfd/`` files (relative to ``root``) a job of ``kind`` (a key of :data:`JOBS`) imports.

    Parameters
    ----------
    kind : str
        The job's kind, e.g. ``"execute"`` (``python -m lfd batch execute ...``).
    root : path
        The repository (holding ``lfd/``).
    task : str, optional
        The job's task (``rope``, ``sculpt``, ...): the lazy imports of the other tasks' world
        modules (``lfd.sim.<name>`` for each name in ``tasks``) are left out.
    tasks : tuple of str
        Every task name (``conf/task/*.yaml``).
    """
    if kind not in JOBS:
        raise ValueError(f"unknown job kind {kind!r}; known: {sorted(JOBS)}")
    g = _graph(root)
    module, function = JOBS[kind][1].split(":")
    others = {f"lfd.sim.{t}" for t in tasks if t != task} if task is not None else set()

    def skip(importer: str, target: str) -> bool:
        if importer in CLI_MODULES and (target == STAGES_PACKAGE or target.startswith(STAGES_PACKAGE + ".")):
            return True  # the dispatch to a stage: the job's own stage is added below
        if importer.startswith(TASKS_PACKAGE + ".") and importer != f"{TASKS_PACKAGE}.{task}":
            return True  # another task's spec: its loaders import its world only for a job of that task
        return any(target == o or target.startswith(o + ".") for o in others)

    key = ("lfd.__main__", frozenset(others), task)
    if key not in g.closures:
        g.closures[key] = g.closure({"lfd.__main__"}, skip)
    stage = g.closure(g.function_imports(module, function), skip, partial={module})
    return g.files(g.closures[key] | stage)
