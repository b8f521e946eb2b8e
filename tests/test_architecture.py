"""The import rules of docs/architecture.md, read from every module's source.

Every module of planecal_core and planecal_tui is parsed with `ast`; an
import counts wherever it is written: at module level, inside a function,
under ``if TYPE_CHECKING:`` (for the rules that allow none there) and as a
string given to ``importlib.import_module`` or ``__import__`` (an f-string
counts as every module its constant prefix could name). A failure names the
file, the line, what it imports and the rule.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.support.paths import ROOT

PACKAGES = ("planecal_core", "planecal_tui")
#: The model and the solver (docs/architecture.md: layers 1 and 2).
MODEL = tuple(f"planecal_core.{name}" for name in
              ("transforms", "kinematics", "encoder", "sensor", "plane", "model", "ik", "solver", "quality",
               "calibration"))
#: The file formats: documents read and written, and where they are found.
FILES = tuple(f"planecal_core.{name}" for name in ("profile", "samples", "truth", "schema", "profile_search"))
#: What a model function may name in its annotations only: the things it is handed.
MODEL_TYPES = ("planecal_core.profile", "planecal_core.samples")
#: Modules that move bytes to and from a device.
TRANSPORTS = ("socket", "socketserver", "select", "selectors", "ssl", "asyncio", "serial", "termios", "tty", "pty")


@dataclass(frozen=True)
class Import:
    """One import of one module.

    Attributes
    ----------
    target : str
        What the statement names: ``X`` of ``import X`` and ``from X import y``, resolved.
    modules : tuple of str
        The modules it loads: for ``from X import y``, ``X.y`` when that is a
        module of planecal, else ``X``; outside planecal both may be meant.
    line : int
    types_only : bool
        Under ``if TYPE_CHECKING:``.
    prefix : bool
        A computed name: any module whose name starts with `target` may be meant.
    """

    target: str
    modules: tuple[str, ...]
    line: int
    types_only: bool
    prefix: bool = False

    def reaches(self, module: str) -> bool:
        """This import may load `module` or a module inside it."""
        if self.prefix:
            return module.startswith(self.target) or _within(self.target.rstrip("."), module)
        return any(_within(candidate, module) for candidate in self.modules)


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _package_of(path: Path) -> str:
    name = module_name(path)
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def _resolve(package: str, level: int, name: str | None) -> str:
    base = package.split(".")
    base = base[:len(base) - (level - 1)] if level else []
    return ".".join([*base, *([name] if name else [])]) if level else (name or "")


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _dynamic_target(call: ast.Call, module: str, package: str) -> tuple[str, bool] | None:
    """What ``import_module(name[, package])`` or ``__import__(name)`` loads: (name, is a prefix), or None."""
    func = call.func
    called = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else None
    if called not in ("import_module", "__import__") or not call.args:
        return None
    name = call.args[0]
    if isinstance(name, ast.Constant) and isinstance(name.value, str):
        text, prefix = name.value, False
    elif isinstance(name, ast.JoinedStr):
        head = name.values[0] if name.values else None
        text = head.value if isinstance(head, ast.Constant) and isinstance(head.value, str) else ""
        prefix = True
    else:
        return ("", True)  # a name not known before it runs: it may be anything
    if text.startswith("."):
        anchor = call.args[1] if len(call.args) > 1 else None
        if isinstance(anchor, ast.Constant) and isinstance(anchor.value, str):
            base = anchor.value
        elif isinstance(anchor, ast.Name) and anchor.id == "__name__":
            base = module
        else:
            base = package
        level = len(text) - len(text.lstrip("."))
        text = _resolve(base, level, text.lstrip(".") or None) + ("." if prefix and not text.lstrip(".") else "")
    return text, prefix


def imports_of(source: str, module: str, package: str, known: frozenset[str] = frozenset()) -> list[Import]:
    """Every import in `source`, the source of `module` in `package`; `known`: planecal's module names."""
    found: list[Import] = []

    def loaded(target: str, names: tuple[str, ...]) -> tuple[str, ...]:
        if target.startswith(PACKAGES):
            return tuple(dict.fromkeys(f"{target}.{n}" if f"{target}.{n}" in known else target for n in names))
        return (target, *(f"{target}.{n}" for n in names))

    def visit(node: ast.AST, types_only: bool) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.body:
                visit(child, True)
            for child in node.orelse:
                visit(child, types_only)
            return
        if isinstance(node, ast.Import):
            found.extend(Import(alias.name, (alias.name,), node.lineno, types_only) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(package, node.level, node.module)
            names = tuple(a.name for a in node.names)
            found.append(Import(target, loaded(target, names), node.lineno, types_only))
        elif isinstance(node, ast.Call):
            dynamic = _dynamic_target(node, module, package)
            if dynamic is not None:
                found.append(Import(dynamic[0], (dynamic[0],), node.lineno, types_only, prefix=dynamic[1]))
        for child in ast.iter_child_nodes(node):
            visit(child, types_only)

    visit(ast.parse(source), False)
    return found


def sources() -> list[Path]:
    return sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py"))


KNOWN_MODULES = frozenset(module_name(p) for p in sources())


@dataclass(frozen=True)
class Rule:
    """Modules `importers` never import `forbidden` (nor, with `allowed`, anything of planecal outside it).

    Attributes
    ----------
    name : str
        The rule as docs/architecture.md states it.
    importers : tuple of str
        Modules or packages the rule binds.
    forbidden : tuple of str
        Modules or packages they must not import.
    types_only : tuple of str
        Of `forbidden`, those allowed under ``if TYPE_CHECKING:``.
    allowed : tuple of str or None
        When given, the only modules of planecal they may import.
    exempt : tuple of str
        Of `importers`, those the rule does not bind.
    """

    name: str
    importers: tuple[str, ...]
    forbidden: tuple[str, ...] = ()
    types_only: tuple[str, ...] = ()
    allowed: tuple[str, ...] | None = None
    exempt: tuple[str, ...] = ()

    def binds(self, module: str) -> bool:
        return (any(_within(module, m) for m in self.importers)
                and not any(_within(module, m) for m in self.exempt))

    def broken_by(self, imp: Import, module: str) -> str | None:
        """What `imp` of `module` breaks, or None."""
        for target in self.forbidden:
            if imp.reaches(target) and not (imp.types_only and target in self.types_only):
                return target
        if self.allowed is not None:
            for loaded in imp.modules:
                if (imp.prefix or loaded.startswith(PACKAGES)) and not any(_within(loaded, ok) for ok in self.allowed):
                    return loaded or "a computed name"
        return None


RULES = [
    Rule("the core never imports the TUI", ("planecal_core",), ("planecal_tui", "textual", "plotext")),
    Rule("the protocol modules are bytes only: no transport, no socket, no serial port",
         ("planecal_core.hal.rt_protocol", "planecal_core.hal.zs_protocol"), TRANSPORTS,
         allowed=("planecal_core.errors", "planecal_core.hal.faults")),
    Rule("hal never imports sim (the simulator is a device backend found by entry point)",
         ("planecal_core.hal",), ("planecal_core.sim",)),
    Rule("hal is below sampling and analysis",
         ("planecal_core.hal",), ("planecal_core.sampling", "planecal_core.analysis", "planecal_core.solver",
                                  "planecal_core.calibration")),
    Rule("the model never imports file formats (Profile and SampleSet under TYPE_CHECKING only)",
         MODEL, FILES, types_only=MODEL_TYPES),
    Rule("the model and the solver are the bottom layers: no cell, no analysis, no front end",
         MODEL, ("planecal_core.hal", "planecal_core.sim", "planecal_core.sampling", "planecal_core.analysis",
                 "planecal_core.workflows", "planecal_core.cli", "planecal_core.report_text")),
    Rule("the model is below the solver", MODEL,
         ("planecal_core.solver", "planecal_core.quality", "planecal_core.calibration"),
         exempt=("planecal_core.solver", "planecal_core.quality", "planecal_core.calibration")),
    Rule("the file formats sit beside the model: no solver, no cell, no analysis, no front end", FILES,
         ("planecal_core.solver", "planecal_core.quality", "planecal_core.calibration", "planecal_core.hal",
          "planecal_core.sim",
          "planecal_core.sampling", "planecal_core.analysis", "planecal_core.workflows", "planecal_core.cli",
          "planecal_core.report_text")),
    Rule("sampling never imports sim (plate geometry is plane.Plate)", ("planecal_core.sampling",),
         ("planecal_core.sim",)),
    Rule("the analysis works on data, not on the cell", ("planecal_core.analysis",),
         ("planecal_core.hal", "planecal_core.sim", "planecal_core.sampling")),
    Rule("only the front ends import the workflows", ("planecal_core",), ("planecal_core.workflows",),
         exempt=("planecal_core.workflows", "planecal_core.cli")),
    Rule("nothing in the core imports the command line but the command line",
         ("planecal_core",), ("planecal_core.cli",), exempt=("planecal_core.cli",)),
    Rule("errors and spawning are neutral: they import nothing of planecal",
         ("planecal_core.errors", "planecal_core.spawning"), PACKAGES),
]

#: Imports that break a rule today, with why they stay (each is reported; the
#: test fails when one goes, so that this list shrinks with the code).
KNOWN: dict[tuple[str, str, str], str] = {}


def violations(rule: Rule) -> set[tuple[str, str, str]]:
    """(file, target, rule name) of every import that breaks `rule`, with the lines for the message."""
    found = {}
    for path in sources():
        module = module_name(path)
        if not rule.binds(module):
            continue
        for imp in imports_of(path.read_text(), module, _package_of(path), KNOWN_MODULES):
            target = rule.broken_by(imp, module)
            if target is not None:
                key = (str(path.relative_to(ROOT)), target, rule.name)
                found.setdefault(key, []).append(
                    f"{key[0]}:{imp.line}: imports {imp.target or 'a computed name'}"
                    f"{' (under TYPE_CHECKING)' if imp.types_only else ''}: breaks '{rule.name}'")
    return found


@pytest.mark.parametrize("rule", RULES, ids=lambda r: r.name)
def test_the_import_rule_holds(rule):
    found = violations(rule)
    new = [line for key, lines in found.items() if key not in KNOWN for line in lines]
    assert not new, "\n".join(new)
    gone = [key for key in KNOWN if key[2] == rule.name and key not in found]
    assert not gone, f"no longer broken, remove from KNOWN: {gone}"


def test_the_tui_uses_only_public_modules_of_the_core():
    private = []
    for path in sources():
        module = module_name(path)
        if not _within(module, "planecal_tui"):
            continue
        for imp in imports_of(path.read_text(), module, _package_of(path), KNOWN_MODULES):
            for loaded in imp.modules:
                if loaded.startswith("planecal_core") and any(p.startswith("_") for p in loaded.split(".")):
                    private.append(f"{path.relative_to(ROOT)}:{imp.line}: imports {loaded}, a private module")
    assert not private, "\n".join(private)


def test_every_module_is_read_and_every_rule_binds_one():
    modules = {module_name(p) for p in sources()}
    assert {"planecal_core.hal.rt_protocol", "planecal_core.plane", "planecal_tui.app"} <= modules
    for rule in RULES:
        assert any(rule.binds(m) for m in modules), rule.name


SAMPLE = '''
import socket
from typing import TYPE_CHECKING
import importlib
from . import faults
from ..sim import cell as sim_cell

if TYPE_CHECKING:
    from ..profile import Profile
else:
    import serial

def later():
    from planecal_tui import app
    return importlib.import_module("planecal_core.sim.backend")

def relative():
    return importlib.import_module(".drivers", __package__), __import__("textual")

def computed(name):
    return importlib.import_module(f"planecal_core.{name}"), importlib.import_module(name)
'''


def test_every_form_of_import_is_seen():
    found = imports_of(SAMPLE, "planecal_core.hal.fake", "planecal_core.hal", KNOWN_MODULES)
    seen = {(i.target, i.line, i.types_only, i.prefix) for i in found}
    assert {("socket", 2, False, False), ("planecal_core.hal", 5, False, False),
            ("planecal_core.sim", 6, False, False), ("planecal_core.profile", 9, True, False),
            ("serial", 11, False, False), ("planecal_tui", 14, False, False),
            ("planecal_core.sim.backend", 15, False, False), ("planecal_core.hal.drivers", 18, False, False),
            ("textual", 18, False, False), ("planecal_core.", 21, False, True), ("", 21, False, True)} <= seen
    by_line = {i.line: i for i in found}
    assert by_line[5].modules == ("planecal_core.hal.faults",) and by_line[6].modules == ("planecal_core.sim.cell",)
    rule = next(r for r in RULES if r.name.startswith("hal never imports sim"))
    assert rule.broken_by(by_line[6], "planecal_core.hal.fake") == "planecal_core.sim"  # from ..sim import cell
    assert rule.broken_by(by_line[15], "planecal_core.hal.fake") == "planecal_core.sim"  # a string
    assert rule.broken_by(by_line[5], "planecal_core.hal.fake") is None
    # An f-string under planecal_core may name the simulator; one under another package may not.
    assert rule.broken_by(Import("planecal_core.", (), 1, False, prefix=True), "m") == "planecal_core.sim"
    assert rule.broken_by(Import("planecal_core.cli.", (), 1, False, prefix=True), "m") is None
    model = next(r for r in RULES if r.name.startswith("the model never imports file formats"))
    assert model.broken_by(by_line[9], "planecal_core.model") is None  # Profile, for types only
    truth = Import("planecal_core.truth", ("planecal_core.truth",), 1, True)
    assert model.broken_by(truth, "planecal_core.model") == "planecal_core.truth"  # never, not even for types
    protocols = next(r for r in RULES if r.name.startswith("the protocol modules"))
    assert protocols.broken_by(by_line[2], "planecal_core.hal.rt_protocol") == "socket"
    assert protocols.broken_by(by_line[5], "planecal_core.hal.rt_protocol") is None  # from . import faults
    # The package itself is all of hal, transports too; so is a sibling module.
    hal = Import("planecal_core.hal", ("planecal_core.hal",), 1, False)
    assert protocols.broken_by(hal, "planecal_core.hal.rt_protocol") == "planecal_core.hal"
    drivers = next(i for i in found if i.target == "planecal_core.hal.drivers")  # a relative string
    assert protocols.broken_by(drivers, "planecal_core.hal.rt_protocol") == "planecal_core.hal.drivers"
