"""No traceback from any input: property-based fuzzing of profiles, TOML, options and commands.

Each class of input is fed to the loader or to ``planecal`` in this process
(`planecal_core.cli.main`): random bytes and text as a profile, the shipped
profiles (and truth files) with keys set to random values of random types
(NaN, infinity, huge integers, nested arrays, tables), nesting thousands
deep, thousands of ``[[plane]]`` tables, and random text for every option
of every command.
Each must end in success or in one line on stderr naming the file, key or
option, with exit status 2 (or 1 for a fit or a plan that cannot be made
from valid input); an exception out of `main` is a traceback, a failure.
The sample and pose file loaders are fuzzed with the sample parser.

Bounded for `make test`: derandomized (the same inputs every run, no example
database) and a fixed number of examples per test; the module prints how
many inputs each class tried and how they ended.
"""

from __future__ import annotations

import argparse
import copy
import json
import string
import tomllib
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planecal_core import load_profile, load_truth
from planecal_core.cli import build_parser, main
from planecal_core.errors import InputError
from planecal_core.sim import make_truth
from tests.support.paths import EXAMPLE_SAMPLES, EXAMPLE_TRUTH, MC70, MC70_3PLANES, UR5

#: Inputs tried, by class, and how each ended: (class, end) -> count.
TRIED: Counter[tuple[str, str]] = Counter()
SHIPPED = {path.stem: path.read_text() for path in (MC70, MC70_3PLANES, UR5)}
DOCUMENTS = {name: tomllib.loads(text) for name, text in SHIPPED.items()}


def fuzz(examples: int) -> Any:
    """The settings of one fuzz test: `examples` inputs, the same ones every run."""
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module", autouse=True)
def summary(request):
    """Print, after the module, the count of inputs per class and how each class ended."""
    yield
    capture = request.config.pluginmanager.getplugin("capturemanager")
    lines = ["", f"fuzz suite: {sum(TRIED.values())} inputs"]
    for kind in sorted({k for k, _ in TRIED}):
        ends = ", ".join(f"{end} {n}" for (k, end), n in sorted(TRIED.items()) if k == kind)
        lines.append(f"  {kind}: {sum(n for (k, _), n in TRIED.items() if k == kind)} ({ends})")
    with capture.global_and_fixture_disabled():
        print("\n".join(lines))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def loads_or_names_the_file(path: Path, kind: str) -> None:
    """`load_profile` of `path` gives a profile or one InputError line that starts with the file."""
    try:
        load_profile(path)
    except InputError as exc:
        message = str(exc)
        assert message.startswith(str(path)) and "\n" not in message, message
        TRIED[kind, "refused"] += 1
    else:
        TRIED[kind, "accepted"] += 1


def planecal(argv: list[str], capsys: pytest.CaptureFixture[str], kind: str, *names: str) -> int:
    """Run ``planecal ARGV``: success, or one stderr line naming one of `names` with status 2 (1: a fit or plan
    that cannot be made)."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's refusal
        code = exc.code if isinstance(exc.code, int) else 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err, err
    if code != 0:
        lines = err.strip().splitlines()
        assert code in (1, 2) and len(lines) == 1, (code, err)
        if code == 2:
            # A name with a control character is written escaped.
            assert any(n in lines[0] or ascii(n)[1:-1] in lines[0] for n in names), (names, lines[0])
    TRIED[kind, f"exit {code}"] += 1
    return int(code)


# --- random values of the types a TOML document holds ---------------------------

SPECIAL_NUMBERS = st.sampled_from([0, -1, 1, 2**31, -2**31 - 1, 2**63, 10**400, 65535, 65536, 99999, 0.0, -0.0,
                                   float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 5e-324, 1e-3])
SCALARS = st.one_of(st.booleans(), st.integers(), SPECIAL_NUMBERS, st.floats(), st.text(max_size=12))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=7)
                      | st.dictionaries(st.text(string.ascii_letters + "_", max_size=6), inner, max_size=4),
                      max_leaves=24)


def paths_of(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path of a document: tables' keys and arrays' indices, to the leaves."""
    out = [prefix] if prefix else []
    if isinstance(value, dict):
        for k, v in value.items():
            out += paths_of(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += paths_of(v, prefix + (i,))
    return out


PATHS = {name: paths_of(doc) for name, doc in DOCUMENTS.items()}
TRUTHS = {"example": json.loads(EXAMPLE_TRUTH.read_text()),
          "written": make_truth(load_profile(MC70_3PLANES), seed=3).to_dict()}


def mutate(draw: st.DrawFn, doc: Any, paths: list[tuple[Any, ...]]) -> None:
    """Set one or two keys of `doc` to random values, remove, nest, scale them or add unknown ones, in place."""
    for _ in range(draw(st.integers(1, 2))):
        path = draw(st.sampled_from(paths))
        parent: Any = doc
        try:
            for part in path[:-1]:
                parent = parent[part]
            old = parent[path[-1]]
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation changed the way there
        action = draw(st.sampled_from(["value", "number", "scale", "scale", "remove", "nest", "unknown"]))
        if action == "scale":
            # Valid documents with unusual numbers: every number below the key scaled alike.
            parent[path[-1]] = scaled(old, draw(st.sampled_from([-1.0, 0.0, 1e-9, 0.5, 0.999, 1.001, 2.0, 1e6])))
        elif action == "value":
            parent[path[-1]] = draw(VALUES)
        elif action == "number":
            parent[path[-1]] = draw(SPECIAL_NUMBERS)
        elif action == "remove" and isinstance(parent, dict):
            del parent[path[-1]]
        elif action == "nest":
            for _ in range(draw(st.integers(1, 20))):
                old = [old]
            parent[path[-1]] = old
        elif action == "unknown" and isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = draw(VALUES)


@st.composite
def mutated_documents(draw: st.DrawFn) -> dict[str, Any]:
    """A shipped profile with one or two keys mutated (`mutate`), and its plates repeated or not."""
    name = draw(st.sampled_from(sorted(DOCUMENTS)))
    doc = copy.deepcopy(DOCUMENTS[name])
    mutate(draw, doc, PATHS[name])
    if draw(st.booleans()) and "plane" in doc:
        doc["plane"] = doc["plane"] * draw(st.sampled_from([0, 2, 3, 101]))
    return doc


@st.composite
def mutated_truths(draw: st.DrawFn) -> dict[str, Any]:
    """A truth document, of the written form or the example's older one, with one or two keys mutated."""
    name = draw(st.sampled_from(sorted(TRUTHS)))
    doc = copy.deepcopy(TRUTHS[name])
    mutate(draw, doc, paths_of(doc))
    return doc


def scaled(value: Any, factor: float) -> Any:
    """`value` with each number multiplied by `factor` (integers stay integers)."""
    if isinstance(value, bool) or isinstance(value, str):
        return value
    if isinstance(value, int):
        return int(value * factor)
    if isinstance(value, float):
        return value * factor
    if isinstance(value, list):
        return [scaled(v, factor) for v in value]
    if isinstance(value, dict):
        return {k: scaled(v, factor) for k, v in value.items()}
    return value


def dump(doc: dict[str, Any], path: Path) -> Path:
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return path


# --- the loader ---------------------------------------------------------------------


@fuzz(150)
@given(st.binary(max_size=600))
def test_random_bytes_as_a_profile(folder, data):
    path = folder / "bytes.toml"
    path.write_bytes(data)
    loads_or_names_the_file(path, "random bytes as a profile")


@fuzz(150)
@given(st.sampled_from(sorted(SHIPPED)), st.lists(st.tuples(st.floats(0, 1), st.integers(0, 40),
                                                            st.text("[]{}=,.\"'#\n -+019einfa_xz", max_size=6)),
                                                  min_size=1, max_size=4))
def test_shipped_profile_text_with_random_edits(folder, name, edits):
    text = SHIPPED[name]
    for where, cut, insert in edits:
        at = int(where * len(text))
        text = text[:at] + insert + text[at + cut:]
    path = folder / "edited.toml"
    path.write_text(text, encoding="utf-8")
    loads_or_names_the_file(path, "shipped profiles with random text edits")


@fuzz(200)
@given(mutated_documents())
def test_shipped_profiles_with_keys_set_to_random_values(folder, doc):
    loads_or_names_the_file(dump(doc, folder / "mutated.toml"), "shipped profiles with random key values")


@fuzz(40)
@given(st.sampled_from(sorted(SHIPPED)), st.integers(1, 3000), st.sampled_from(["[", "{a = "]),
       st.sampled_from(["gain", "origin", "name", "floor_z", "extra"]))
def test_values_nested_deep(folder, name, depth, opener, key):
    closer = "]" if opener == "[" else "}"
    text = SHIPPED[name]
    value = opener * depth + "1" + closer * depth
    at = text.index("[sensor]")
    text = text[:at] + f"{key} = {value}\n" + text[at:] if key in ("extra", "floor_z") else \
        text.replace(f"\n{key} = ", f"\n{key} = {value}\nunused_{key} = ", 1)
    path = folder / "deep.toml"
    path.write_text(text, encoding="utf-8")
    loads_or_names_the_file(path, "values nested 1 to 3000 deep")


@pytest.mark.parametrize("copies", [0, 1, 100, 101, 20_000])
def test_many_plane_tables(folder, copies):
    text = SHIPPED["nachi_mc70"]
    plane = text[text.index("[[plane]]"):text.index("[calibration]")]
    path = folder / "planes.toml"
    path.write_text(text.replace(plane, plane * copies), encoding="utf-8")
    loads_or_names_the_file(path, "0 to 20,000 [[plane]] tables")


@fuzz(150)
@given(mutated_truths())
def test_truth_files_with_keys_set_to_random_values(folder, doc):
    path = folder / "truth.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    try:
        load_truth(path)
    except InputError as exc:
        message = str(exc)
        assert message.startswith(str(path)) and "\n" not in message, message
        TRIED["truth files with random key values", "refused"] += 1
    else:
        TRIED["truth files with random key values", "accepted"] += 1


# --- the commands, with mutated profiles -------------------------------------------

#: Quick commands on the example samples; {profile} and {out} are filled in.
COMMANDS = {
    "calibrate": ["calibrate", str(EXAMPLE_SAMPLES), "--json"],
    "plan": ["plan", str(EXAMPLE_SAMPLES), "--count", "20"],
    "analyze": ["analyze", str(EXAMPLE_SAMPLES), "--bootstrap", "0", "--repeats", "1", "--sizes", "40"],
    "report": ["report", str(EXAMPLE_SAMPLES), "--no-subsets", "--out", "{out}.md", "--overwrite"],
    # These two run (sample, or serve until Ctrl-C) with a profile that loads: only refused ones are given.
    "simulate": ["simulate", "--count", "1", "--out", "{out}.txt", "--truth", "{out}.json", "--overwrite"],
    "emulate": ["emulate", "rt", "laser", "--rt-port", "0"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@fuzz(25)
@given(doc=mutated_documents())
def test_commands_with_mutated_profiles(folder, capsys, command, doc):
    path = dump(doc, folder / "command.toml")
    if command in ("simulate", "emulate"):
        try:
            load_profile(path)
        except InputError:
            pass
        else:
            TRIED[f"planecal {command} with random profiles", "loads: not run"] += 1
            return
    argv = [a.replace("{out}", str(folder / "out")) for a in COMMANDS[command]] + ["--profile", str(path)]
    # A valid profile may make the samples unusable (a sensor range none is in): then the sample file is named.
    planecal(argv, capsys, f"planecal {command} with random profiles", str(path), str(EXAMPLE_SAMPLES))


# --- every option of every command ---------------------------------------------------

#: Each command's arguments that make a complete command line; an option fuzzed replaces its own.
BASE = {
    "calibrate": ["calibrate", str(EXAMPLE_SAMPLES), "--profile", str(MC70)],
    "plan": ["plan", str(EXAMPLE_SAMPLES), "--profile", str(MC70), "--count", "20"],
    "analyze": ["analyze", str(EXAMPLE_SAMPLES), "--profile", str(MC70)],
    "report": ["report", str(EXAMPLE_SAMPLES), "--profile", str(MC70), "--out", "r.md"],
    "simulate": ["simulate", "--profile", str(MC70), "--count", "1", "--out", "s.txt", "--truth", "t.json"],
    "emulate": ["emulate", "rt", "--profile", str(MC70)],
    "sample": ["sample", "--profile", str(MC70), "--count", "1", "--out", "s.txt"],
    "tui": ["tui"],
    "validate": ["validate", str(EXAMPLE_SAMPLES), "--profile", str(MC70)],
    "compensate": ["compensate", str(EXAMPLE_SAMPLES), "--profile", str(MC70), "--nominal", str(MC70),
                   "--out", "c.txt"],
}
#: Commands run to the end when their options parse (quick ones), but for options naming a file to write.
RUN = ("calibrate", "plan")
WRITES = ("--out", "--save-profile")
#: Options naming a file to read: a refusal names the file, not the option.
READS = ("--profile", "--compare", "--nominal")


def options_of(parser: argparse.ArgumentParser) -> list[tuple[str, str]]:
    """(command, option) of every option that takes a value, of every sub-command."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return [(command, action.option_strings[0]) for command, p in sorted(sub.choices.items())
            for action in p._actions if action.option_strings and action.nargs != 0
            and not isinstance(action, argparse._HelpAction)]


PARSER = build_parser()
OPTIONS = options_of(PARSER)
OPTION_TEXT = st.one_of(
    st.text(max_size=10),
    st.integers().map(str),
    st.floats().map(str),
    st.sampled_from(["", "-1", "0", "1", "nan", "inf", "-inf", "1e309", "1e-10", "-0", "1_0", "\u0663", "\uff11",
                     "65535", "65536", "99999", "70000", str(2**63), "9" * 5000, "2,3,4,5", "auto", "1,2,3,4,5,6,7",
                     "0.5", "1.0", "2000"]),
)


@fuzz(250)
@given(st.sampled_from(OPTIONS), OPTION_TEXT)
def test_every_option_with_random_text(folder, capsys, option, text):
    command, flag = option
    base = BASE.get(command, [command])
    if flag in base:
        at = base.index(flag)
        base = base[:at] + base[at + 2:]
    # --flag=TEXT: TEXT is the option's value even when it starts with "-".
    argv = [*base, f"{flag}={text}"]
    kind = f"random text for the options of {command}"
    if command not in RUN or flag in WRITES:
        try:
            PARSER.parse_args(argv)
        except SystemExit as exc:
            err = capsys.readouterr().err.strip().splitlines()
            assert exc.code == 2 and len(err) == 1 and f"argument {flag}" in err[0], err
            TRIED[kind, "exit 2"] += 1
        else:
            TRIED[kind, "parsed"] += 1
        return
    planecal(argv, capsys, kind, text if flag in READS else flag)
