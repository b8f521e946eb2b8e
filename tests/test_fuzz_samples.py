"""Property-based fuzzing of the sample and pose loaders and of ``planecal calibrate`` (issue 9, point 6).

Random bytes, random rows of hostile tokens (huge and unicode integers,
underscores, nan, inf, empty fields, wrong column counts, CSV and space
mixes, torn last lines, byte-order marks, CRLF) and plain numeric rows: every
input is read, or refused with one `InputError` line that names the file
(and its line, for a malformed row); ``planecal calibrate`` ends with 0, 1 or
2, and 2 with exactly one line on stderr naming the file; never a traceback.
Plain rows also check that the numpy fast path reads what the line-by-line
parser reads. Derandomized and bounded: the file runs in seconds.
"""

from __future__ import annotations

import re
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planecal_core import load_profile
from planecal_core.cli import main
from planecal_core.errors import InputError
from planecal_core.samples import _TableReader, load_poses, load_samples
from tests.support.paths import MC70

FUZZ = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
#: How each class of input ended, printed at the end of the module (run with -s to see it).
OUTCOMES: Counter[tuple[str, str]] = Counter()

SAMPLE_HEADERS = ["q1 q2 q3 q4 q5 q6 Dm plane", "q1\tq2\tq3\tq4\tq5\tq6\tDm", "q1,q2,q3,q4,q5,q6,Dm,plane",
                  "Q1 Q2 Q3 Q4 Q5 Q6 DM PLANE", "q1 q2 q3 q4 q5 q6 Dm plane extra", "\ufeffq1 q2 q3 q4 q5 q6 Dm plane",
                  # Joint angles (issue 10), in each unit and case, mixed units and unknown columns.
                  "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm plane", "Q1_RAD,Q2_RAD,Q3_RAD,Q4_RAD,Q5_RAD,Q6_RAD,DM",
                  "q1_Deg\tq2_DEG\tq3_deg\tq4_deg\tq5_deg\tq6_deg\tdm\tplane", "q1_deg q2 q3 q4 q5 q6_rad Dm plane",
                  "q1_grad q2_grad q3_grad q4_grad q5_grad q6_grad Dm",
                  "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm mm"]
POSE_HEADERS = ["q1 q2 q3 q4 q5 q6 plane", "q1,q2,q3,q4,q5,q6,plane", "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg plane"]

HOSTILE_TOKENS = st.sampled_from([
    "", "0", "-0", "1", "+5", "8388608", "-8388608", str(2**31 - 1), str(2**31), str(-(2**31)), str(-(2**31) - 1),
    str(2**63), str(2**64), "9" * 40, "1_000", "\u0661\u0662\u0663", "\uff11", "\u0968", "nan", "NaN", "inf",
    "-inf", "Infinity", "1e999", "1e308", "-1e308", "1e-400", "80.5", "80,5", "92,52", ".5", "5.", "-80.5", "0x10",
    "1e5", "80.5.1", "--1", "1-", "\x00", "\u00a0", "#", "\"", "\"80\"", "\u2028", "\x0c", "é", "\ud800",
])
PLAIN_INT = st.integers(-(2**31), 2**31 - 1).map(str)
PLAIN_DM = st.decimals(min_value=0, max_value=10**6, places=6, allow_nan=False).map(str)
#: Joint angles as a controller writes them: up to 15 digits, a sign, "-0" and "-0.0" among them.
PLAIN_ANGLE = st.one_of(st.decimals(min_value=-(10**6), max_value=10**6, places=9, allow_nan=False).map(str),
                        st.sampled_from(["-0", "-0.0", "0", "360", "-179.999999999999"]))


def row_text(tokens: list[str], separator: str) -> str:
    return separator.join(tokens)


@st.composite
def hostile_files(draw: st.DrawFn, headers: list[str]) -> bytes:
    """A header and rows of hostile and ordinary tokens, any separators and line ends."""
    lines = [draw(st.sampled_from(headers + ["# comment", "", "a b c"]))]
    for _ in range(draw(st.integers(0, 6))):
        n = draw(st.integers(5, 9))
        tokens = draw(st.lists(st.one_of(HOSTILE_TOKENS, PLAIN_INT, PLAIN_DM), min_size=n, max_size=n))
        lines.append(row_text(tokens, draw(st.sampled_from([" ", "\t", ",", " ,", "  \t", ";"]))))
    ending = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    text = ending.join(lines) + draw(st.sampled_from([ending, "", "\n1 2 3"]))
    prefix = draw(st.sampled_from([b"", b"\xef\xbb\xbf"]))
    return prefix + text.encode("utf-8", "surrogatepass")


@st.composite
def plain_files(draw: st.DrawFn) -> tuple[bytes, str]:
    """Well-formed sample files of plain numbers (counts, or joint angles) in the text or CSV format, and their
    suffix."""
    csv = draw(st.booleans())
    separator = "," if csv else draw(st.sampled_from(["\t", " ", "  ", " \t"]))
    suffix = draw(st.sampled_from(["", "_deg", "_rad"]))
    joint = PLAIN_ANGLE if suffix else PLAIN_INT
    rows = draw(st.lists(st.tuples(st.lists(joint, min_size=6, max_size=6), PLAIN_DM, st.integers(1, 1)),
                         min_size=1, max_size=30))
    mark = "." if csv else draw(st.sampled_from([".", ","]))
    lines = [separator.join([f"q{j}{suffix}" for j in range(1, 7)] + ["Dm", "plane"])]
    lines += [separator.join([*(q.replace(".", mark) for q in joints), dm.replace(".", mark), str(plane)])
              for joints, dm, plane in rows]
    return ("\n".join(lines) + draw(st.sampled_from(["\n", ""]))).encode(), ".csv" if csv else ".txt"


@st.composite
def mutated_files(draw: st.DrawFn) -> tuple[bytes, int | None]:
    """A sample file of plausible rows (counts, or joint angles) with one field replaced by a hostile token, and that
    field's line."""
    n_rows = draw(st.integers(1, 20))
    suffix = draw(st.sampled_from(["", "_deg", "_rad"]))
    lines = [" ".join(f"q{j}{suffix}" for j in range(1, 7)) + " Dm plane"]
    for _ in range(n_rows):
        if suffix:
            joints = [f"{draw(st.floats(-1, 1)) * (60 if suffix == '_deg' else 1):.9f}" for _ in range(6)]
        else:
            joints = [str(8388608 + draw(st.integers(-20000, 20000))) for _ in range(6)]
        lines.append(" ".join([*joints, f"{draw(st.floats(66, 94)):.5f}", "1"]))
    row = draw(st.integers(1, n_rows))
    fields = lines[row].split(" ")
    fields[draw(st.integers(0, 7))] = draw(HOSTILE_TOKENS)
    lines[row] = " ".join(fields)
    return ("\n".join(lines) + "\n").encode("utf-8", "surrogatepass"), row + 1


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    yield tmp_path_factory.mktemp("fuzz")
    print("\nfuzz outcomes (class, outcome): count")
    for (kind, outcome), count in sorted(OUTCOMES.items()):
        print(f"  {kind:24s} {outcome:24s} {count}")


@pytest.fixture(scope="module")
def profile():
    return load_profile(MC70)


LINE_OF = re.compile(r"^(?P<path>.+?)(:(?P<line>\d+))?: ")


def check_error(exc: InputError, path, kind: str) -> None:
    """One line, naming `path` (and a line number where there is one)."""
    message = str(exc)
    assert "\n" not in message and "\r" not in message, message
    assert message.startswith(f"{path}:"), message
    match = LINE_OF.match(message)
    assert match is not None and match["path"] == str(path), message
    OUTCOMES[(kind, "InputError, line named" if match["line"] else "InputError, file named")] += 1


def load_each(path, profile, kind: str) -> None:
    for name, loader, args in (("samples", load_samples, ()), ("samples+profile", load_samples, (profile,)),
                               ("poses", load_poses, (profile,))):
        try:
            loader(path, *args)
        except InputError as exc:
            check_error(exc, path, f"{kind}/{name}")
        else:
            OUTCOMES[(f"{kind}/{name}", "read")] += 1


@FUZZ
@given(data=st.binary(max_size=300), suffix=st.sampled_from([".txt", ".csv"]))
def test_random_bytes_are_read_or_refused_in_one_line(folder, profile, data, suffix):
    path = folder / f"bytes{suffix}"
    path.write_bytes(data)
    load_each(path, profile, "bytes")


@FUZZ
@given(data=hostile_files(SAMPLE_HEADERS + POSE_HEADERS), suffix=st.sampled_from([".txt", ".csv"]))
def test_hostile_rows_are_read_or_refused_in_one_line(folder, profile, data, suffix):
    path = folder / f"rows{suffix}"
    path.write_bytes(data)
    load_each(path, profile, "rows")


@FUZZ
@given(data=mutated_files())
def test_one_bad_field_is_named_by_its_line(folder, profile, data):
    body, line = data
    path = folder / "mutated.txt"
    path.write_bytes(body)
    for name, args in (("samples", ()), ("samples+profile", (profile,))):
        try:
            load_samples(path, *args)
        except InputError as exc:
            check_error(exc, path, f"mutated/{name}")
            assert str(exc).startswith(f"{path}:{line}: "), exc
        else:
            OUTCOMES[(f"mutated/{name}", "read")] += 1


@settings(FUZZ, max_examples=150)
@given(data=plain_files())
def test_plain_rows_read_the_same_with_and_without_the_fast_path(folder, data):
    body, suffix = data
    path = folder / f"plain{suffix}"
    path.write_bytes(body)
    try:
        fast = load_samples(path)
    except InputError as exc:
        check_error(exc, path, "plain")
        return
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_TableReader, "_fast", lambda self, block, first_line: False)
        slow = load_samples(path)
    assert fast.joint_unit is slow.joint_unit
    for name in ("joints", "distances", "planes", "rows", "lines"):
        assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes(), name
    assert fast.bad_read_rows == slow.bad_read_rows
    OUTCOMES[("plain", "read, fast = slow")] += 1


# capsys is read out at the start of each example: nothing is carried over between them.
@settings(FUZZ, max_examples=150,
          suppress_health_check=[*FUZZ.suppress_health_check, HealthCheck.function_scoped_fixture])
@given(data=st.one_of(hostile_files(SAMPLE_HEADERS), st.binary(max_size=200), mutated_files().map(lambda m: m[0])),
       suffix=st.sampled_from([".txt", ".csv"]))
def test_calibrate_ends_with_a_status_and_one_line_never_a_traceback(folder, data, suffix, capsys):
    path = folder / f"cli{suffix}"
    path.write_bytes(data)
    capsys.readouterr()
    status = main(["calibrate", str(path), "--profile", str(MC70)])
    err = capsys.readouterr().err
    assert status in (0, 1, 2), status
    assert "Traceback" not in err and "internal error" not in err
    if status == 2:
        assert err.count("\n") == 1 and err.startswith(f"planecal calibrate: {path}:"), err
    OUTCOMES[("cli/calibrate", f"exit {status}")] += 1


def test_a_fuzzed_big_count_reaches_the_cli_as_one_line(folder, capsys):
    # The case of the issue, through the command: 2^63 used to be an OverflowError traceback.
    path = folder / "big-count.txt"
    path.write_text("q1 q2 q3 q4 q5 q6 Dm\n" + f"{2**63} 2 3 4 5 6 80\n")
    assert main(["calibrate", str(path), "--profile", str(MC70)]) == 2
    err = capsys.readouterr().err
    assert err == (f"planecal calibrate: {path}:2: column 1 (q1): encoder count '9223372036854775808' is outside "
                   "the encoder's 32-bit range -2147483648 to 2147483647\n")
    assert np.iinfo(np.int32).max == 2**31 - 1
