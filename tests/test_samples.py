import re

import numpy as np
import pytest

from planecal_core import SampleSet, SampleWriter, load_poses, load_samples
from planecal_core import samples as samples_module
from planecal_core.errors import InputError
from planecal_core.samples import _TableReader
from tests.support.paths import EXAMPLE_SAMPLES

SEED_TABLE = """q1\tq2\tq3\tq4\tq5\tq6\tDm
8416544\t8371251\t8443192\t8360940\t8321861\t8334082\t92,52
8413857\t8368248\t8434524\t8358003\t8326447\t8334590\t85,30
8406018\t8362710\t8437072\t8345914\t8316588\t8340976\t69,86
84163000\t8379234\t8436265\t8353210\t8344995\t8338298\t67,34
8413598\t8364575\t8446433\t8371446\t8312776\t8340034\t73,95
"""


def test_seed_example_table_parses_and_flags_its_typo(tmp_path, mc70):
    path = tmp_path / "seed.txt"
    path.write_text(SEED_TABLE)
    samples = load_samples(path, mc70)
    assert len(samples) == 4
    assert list(samples.rows) == [1, 2, 3, 5]
    np.testing.assert_allclose(samples.distances * 1e3, [92.52, 85.30, 69.86, 73.95])
    assert samples.counts[0, 0] == 8416544 and samples.counts.dtype == np.int64
    assert len(samples.warnings) == 1
    assert f"{path}:5:" in samples.warnings[0] and "q1 = 84163000" in samples.warnings[0]
    assert list(samples.planes) == [0, 0, 0, 0]


def test_without_a_profile_nothing_is_excluded(tmp_path):
    path = tmp_path / "seed.txt"
    path.write_text(SEED_TABLE)
    assert len(load_samples(path)) == 5


def test_comments_spaces_plane_column_and_bad_reads(tmp_path):
    path = tmp_path / "s.txt"
    path.write_text(
        "# a comment\nq1 q2 q3 q4 q5 q6 Dm plane\n"
        "1 2 3 4 5 6 80.5 2\n# between rows\n1 2 3 4 5 6 0 1\n7 8 9 10 11 12 70.25 1\n"
    )
    samples = load_samples(path)
    assert list(samples.rows) == [1, 3] and samples.bad_read_rows == [2] and samples.bad_reads == 1
    assert list(samples.planes) == [1, 0]


def test_csv_format(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("q1,q2,q3,q4,q5,q6,Dm,plane\n1,2,3,4,5,6,80.5,1\n1,2,3,4,5,6,0,1\n")
    samples = load_samples(path)
    assert len(samples) == 1 and samples.bad_reads == 1
    assert samples.distances[0] == pytest.approx(0.0805)


@pytest.mark.parametrize(
    "body,message",
    [
        (
            "q1 q2 q3 q4 q5 q6 Dm\n1 2 x3 4 5 6 80\n",
            r"s\.txt:2: column 3 \(q3\): expected an integer encoder count, got 'x3'",
        ),
        (
            "q1 q2 q3 q4 q5 q6 Dm\n1 2 3 4 5 6 8o.5\n",
            r"s\.txt:2: column 7 \(Dm\): expected a distance in mm >= 0, got '8o\.5'",
        ),
        ("q1 q2 q3 q4 q5 q6 Dm\n1 2 3 4 5 6 -1\n", r"s\.txt:2: column 7 \(Dm\)"),
        ("q1 q2 q3 q4 q5 q6 Dm\n1 2 3 4 5 6 nan\n", r"s\.txt:2: column 7 \(Dm\)"),
        ("q1 q2 q3 q4 q5 q6 Dm\n1 2 3 4 5 6\n", r"s\.txt:2: expected 7 fields, got 6"),
        ("q1 q2 q3 q4 q5 q6 Dm plane\n1 2 3 4 5 6 80 0\n", r"s\.txt:2: column 8 \(plane\)"),
        ("a b c\n", r"s\.txt:1: expected the header"),
        ("# only a comment\n", r"s\.txt: no header line"),
    ],
)
def test_malformed_files_name_file_line_and_column(tmp_path, body, message):
    path = tmp_path / "s.txt"
    path.write_text(body)
    with pytest.raises(InputError, match=message):
        load_samples(path)


def test_plane_beyond_the_profile_is_named(tmp_path, mc70):
    path = tmp_path / "s.txt"
    path.write_text("q1 q2 q3 q4 q5 q6 Dm plane\n8388608 8388608 8388608 8388608 8388608 8388608 80 2\n")
    with pytest.raises(InputError, match=r"s\.txt:2: column 8 \(plane\): expected a plane number 1 to 1"):
        load_samples(path, mc70)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(InputError, match="cannot read sample file"):
        load_samples(tmp_path / "nope.txt")
    binary = tmp_path / "b.txt"
    binary.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(InputError, match="not a text sample file"):
        load_samples(binary)


def test_writer_flushes_each_row_and_resumes(tmp_path):
    path = tmp_path / "run.txt"
    writer = SampleWriter(path, comments=["run 1"])
    writer.append([1, 2, 3, 4, 5, 6], 80.12345, 1)
    # On disk before close: another reader sees the row now.
    assert len(load_samples(path)) == 1
    writer.append([1, 2, 3, 4, 5, 6], None, 1)
    writer.close()
    with pytest.raises(InputError, match="file exists"):
        SampleWriter(path)
    # A torn last line (a killed writer) is cut off when the run resumes.
    with open(path, "a") as f:
        f.write("9 9 9")
    with SampleWriter(path, resume=True) as again:
        assert again.rows_before == 2
        again.append([7, 8, 9, 10, 11, 12], 70.0, 1)
    samples = load_samples(path)
    assert list(samples.rows) == [1, 3] and samples.bad_reads == 1
    assert samples.distances[0] == pytest.approx(0.08012345)


def test_resume_keeps_a_complete_last_row_without_newline(tmp_path):
    path = tmp_path / "hand.txt"
    path.write_text("q1 q2 q3 q4 q5 q6 Dm\n1 2 3 4 5 6 80.5")
    with SampleWriter(path, resume=True) as writer:
        assert writer.rows_before == 1
        writer.append([1, 2, 3, 4, 5, 6], 81.0, 1)
    np.testing.assert_allclose(load_samples(path).distances, [0.0805, 0.081])


HEADER = "q1 q2 q3 q4 q5 q6 Dm plane\n"
ROW = "8388608 8388608 8388608 8388608 8388608 8388608 80.5 1\n"


def _one_error(path, body, profile=None, loader=load_samples):
    path.write_text(body, encoding="utf-8")
    with pytest.raises(InputError) as info:
        loader(path, profile) if profile is not None else loader(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}:")
    return message


@pytest.mark.parametrize("count,message", [
    (str(2**63), r"s\.txt:3: column 2 \(q2\): encoder count '9223372036854775808' is outside the encoder's 32-bit "
                 r"range -2147483648 to 2147483647"),
    (str(2**31), r"s\.txt:3: column 2 \(q2\): encoder count '2147483648' is outside"),
    (str(-(2**31) - 1), r"s\.txt:3: column 2 \(q2\): encoder count '-2147483649' is outside"),
    ("9" * 5000, r"s\.txt:3: column 2 \(q2\): encoder count '9{40}'\.\.\. is outside"),
    ("1_000", r"s\.txt:3: column 2 \(q2\): expected an integer encoder count, got '1_000'"),
    ("\u0661\u0662\u0663", r"s\.txt:3: column 2 \(q2\): expected an integer encoder count, got '١٢٣'"),
    ("\uff11\uff12", r"s\.txt:3: column 2 \(q2\): expected an integer encoder count"),
    ("+5", r"s\.txt:3: column 2 \(q2\): expected an integer encoder count, got '\+5'"),
    ("5.0", r"s\.txt:3: column 2 \(q2\): expected an integer encoder count, got '5\.0'"),
])
def test_counts_are_plain_ascii_integers_within_32_bits(tmp_path, count, message):
    body = HEADER + ROW + f"1 {count} 3 4 5 6 80 1\n"
    assert re.match(message, _one_error(tmp_path / "s.txt", body).split("/")[-1])


def test_counts_at_the_32_bit_limits_are_read(tmp_path):
    path = tmp_path / "s.txt"
    path.write_text(HEADER + f"{2**31 - 1} {-(2**31)} -0 0 0007 -12 80 1\n")
    assert load_samples(path).counts.tolist() == [[2**31 - 1, -(2**31), 0, 0, 7, -12]]


def test_a_huge_count_in_a_pose_file_is_a_clean_error(tmp_path, mc70):
    body = "q1 q2 q3 q4 q5 q6 plane\n" + f"1 2 3 4 5 {2**64} 1\n"
    message = _one_error(tmp_path / "p.txt", body, mc70, load_poses)
    assert re.search(r"p\.txt:2: column 6 \(q6\): encoder count '18446744073709551616' is outside", message)


@pytest.mark.parametrize("dm,message", [
    ("nan", "expected a distance in mm >= 0, got 'nan'"),
    ("inf", "expected a distance in mm >= 0, got 'inf'"),
    ("-inf", "expected a distance in mm >= 0, got '-inf'"),
    ("1e999", "expected a finite distance in mm, got '1e999'"),
    ("8_0.5", "expected a distance in mm >= 0, got '8_0.5'"),
    ("\u0668\u0660", "expected a distance in mm >= 0, got '٨٠'"),
    ("-0.5", "expected a distance in mm >= 0, got '-0.5'"),
])
def test_distances_are_finite_ascii_decimals(tmp_path, dm, message):
    assert _one_error(tmp_path / "s.txt", HEADER + ROW + f"1 2 3 4 5 6 {dm} 1\n").endswith(
        f"s.txt:3: column 7 (Dm): {message}")


def test_large_finite_and_exponent_distances_are_read_and_keep_their_lines(tmp_path):
    # Out of the sensor's range but finite: rejecting it is the calibration's job, naming this line.
    path = tmp_path / "s.txt"
    path.write_text(HEADER + "# a comment\n" + "1 2 3 4 5 6 1e308 1\n\n" + "1 2 3 4 5 6 8.05E1 1\n")
    samples = load_samples(path)
    assert samples.distances.tolist() == [1e308 * 1e-3, 80.5 * 1e-3]
    assert samples.lines.tolist() == [3, 5] and samples.rows.tolist() == [1, 2]


@pytest.mark.parametrize("plane,message", [
    ("0", "expected a plane number 1 to 1, got '0'"),
    ("2", "expected a plane number 1 to 1, got '2'"),
    ("-1", "expected a plane number 1 to 1, got '-1'"),
    ("1.0", "expected a plane number 1 to 1, got '1.0'"),
    ("\u0661", "expected a plane number 1 to 1, got '١'"),
    (str(2**70), "expected a plane number 1 to 1, got '1180591620717411303424'"),
])
def test_plane_numbers_are_positive_within_the_profile(tmp_path, mc70, plane, message):
    body = HEADER + f"8388608 8388608 8388608 8388608 8388608 8388608 80 {plane}\n"
    assert _one_error(tmp_path / "s.txt", body, mc70).endswith(f"s.txt:2: column 8 (plane): {message}")


def test_plane_numbers_without_a_profile_stay_within_32_bits(tmp_path):
    message = _one_error(tmp_path / "s.txt", HEADER + f"1 2 3 4 5 6 80 {2**40}\n")
    assert message.endswith("s.txt:2: column 8 (plane): expected a plane number 1 to 2147483647, got '1099511627776'")


def test_lines_name_file_lines_and_follow_subsets(tmp_path, mc70):
    path = tmp_path / "s.txt"
    path.write_text(SEED_TABLE.replace("85,30\n", "85,30\n# comment\n\n"))
    samples = load_samples(path, mc70)
    # Rows 1, 2, 3 and 5 kept (row 4 is the typo, on line 7 after the comment and the blank line).
    assert samples.rows.tolist() == [1, 2, 3, 5] and samples.lines.tolist() == [2, 3, 6, 8]
    assert f"{path}:7:" in samples.warnings[0]
    part = samples.subset(np.array([False, True, False, True]))
    assert part.lines.tolist() == [3, 8] and part.where(1) == f"{path}:8"
    assert part.subset(np.array([1])).lines.tolist() == [8]


def test_sets_made_in_memory_get_the_lines_of_a_one_line_header():
    samples = SampleSet(np.zeros((2, 6), dtype=np.int64), np.array([0.08, 0.09]), np.zeros(2, dtype=int),
                        np.array([1, 2]))
    assert samples.lines.tolist() == [2, 3]
    with pytest.raises(ValueError, match="3 line numbers for 2 samples"):
        SampleSet(samples.counts, samples.distances, samples.planes, samples.rows, lines=np.array([1, 2, 3]))


def _parse_by_hand(path):
    """The reference parse: Python's int and float on each field of each data line, as the first parser did."""
    counts, distances, planes, lines = [], [], [], []
    for lineno, line in enumerate(path.read_text().split("\n")[1:], start=2):
        if line.strip() and not line.startswith("#"):
            fields = line.split()
            counts.append([int(f) for f in fields[:6]])
            distances.append(float(fields[6].replace(",", ".")) * 1e-3)
            planes.append(int(fields[7]) - 1)
            lines.append(lineno)
    return np.array(counts), np.array(distances), np.array(planes), np.array(lines)


def _load_without_the_fast_path(path, profile=None):
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_TableReader, "_fast", lambda self, block, first_line: False)
        return load_samples(path, profile)


def test_streaming_parse_is_bit_equal_to_the_reference_on_the_example(mc70):
    counts, distances, planes, lines = _parse_by_hand(EXAMPLE_SAMPLES)
    for samples in (load_samples(EXAMPLE_SAMPLES, mc70), _load_without_the_fast_path(EXAMPLE_SAMPLES, mc70)):
        np.testing.assert_array_equal(samples.counts, counts)
        assert samples.distances.tobytes() == distances.tobytes()
        np.testing.assert_array_equal(samples.planes, planes)
        np.testing.assert_array_equal(samples.lines, lines)
        np.testing.assert_array_equal(samples.rows, np.arange(1, len(lines) + 1))


@pytest.mark.parametrize("block_bytes", [1, 7, 64, 1000])
def test_blocks_of_any_size_give_the_same_samples(tmp_path, block_bytes):
    # Mixed layouts, decimal commas, CRLF, a BOM, comments, bad reads and a last line without its newline.
    body = ("\ufeffq1\tq2\tq3\tq4\tq5\tq6\tDm\tplane\r\n# run\r\n"
            + "".join(f"{8388608 + i * 37}\t-{i}\t{i * 1001}\t4\t5\t6\t{70 + i / 7:.{i % 6}f}\t{1 + i % 3}\r\n"
                      for i in range(40))
            + "1 2 3 4 5 6 0 1\n# middle\n\n1  2 3 4 5 6 92,52 2\n1,2 3 4 5 6 7 80 1".replace("1,2 3", "12 3"))
    path = tmp_path / "s.txt"
    path.write_bytes(body.encode("utf-8"))
    whole = load_samples(path)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(samples_module, "BLOCK_BYTES", block_bytes)
        parts = load_samples(path)
    slow = _load_without_the_fast_path(path)
    for other in (parts, slow):
        for name in ("counts", "distances", "planes", "rows", "lines"):
            assert getattr(other, name).tobytes() == getattr(whole, name).tobytes(), name
        assert other.bad_read_rows == whole.bad_read_rows == [41]
    assert len(whole) == 42 and whole.lines[-1] == 47 and whole.distances[-2] == 92.52 * 1e-3


def test_csv_blocks_and_quoted_fields(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("q1,q2,q3,q4,q5,q6,Dm,plane\n" + "".join(f"{i},2,3,4,5,6,{80 + i}.25,1\n" for i in range(30))
                    + '"7", 2 ,3,4,5,6,81.5,1\n')
    samples = load_samples(path)
    assert len(samples) == 31 and samples.counts[-1, 0] == 7 and samples.distances[-1] == 81.5 * 1e-3
    assert _one_error(path, "q1,q2,q3,q4,q5,q6,Dm\n1,2,3,4,5,6,80,5\n").endswith("s.csv:2: expected 7 fields, got 8")
    assert _one_error(path, "q1,q2,q3,q4,q5,q6,Dm\n1,2,3,4,5,6,80,5\n").endswith("s.csv:2: expected 7 fields, got 8")
    assert _one_error(path, "q1,q2,q3,q4,q5,q6,Dm\n1,,3,4,5,6,80\n").endswith(
        "s.csv:2: column 2 (q2): expected an integer encoder count, got ''")
    assert _one_error(path, "q1,q2,q3,q4,q5,q6,Dm\n1,2,3,4,5,6,\"80,5\"\n").endswith(
        "s.csv:2: column 7 (Dm): expected a distance in mm >= 0, got '80,5'")


def test_invalid_utf8_names_its_line(tmp_path):
    path = tmp_path / "s.txt"
    path.write_bytes(HEADER.encode() + ROW.encode() * 3 + b"1 2 3 \xff 5 6 80 1\n")
    with pytest.raises(InputError, match=r"s\.txt:5: not a text sample file \(invalid UTF-8\)"):
        load_samples(path)


def test_the_benchmarks_fast_writer_writes_what_format_row_writes(tmp_path):
    from planecal_core.samples import format_row
    from tests.support.synthetic import format_sample_rows

    rng = np.random.default_rng(3)
    counts = rng.integers(-(2**31), 2**31, (200, 6))
    counts[0] = [0, -1, 1, 2**31 - 1, -(2**31), 10]
    distances = rng.uniform(0, 100, 200)
    distances[[5, 6]] = [0.0, 1e-7]
    planes = rng.integers(1, 20, 200)
    written = format_sample_rows(counts, distances, planes)
    assert written.decode() == "".join(format_row(c, d, k) for c, d, k in zip(counts, distances, planes))
    path = tmp_path / "s.txt"
    path.write_bytes(HEADER.encode() + written)
    samples = load_samples(path)
    # 1e-7 mm is written "0.00000", as format_row writes it: a bad read too.
    assert samples.bad_read_rows == [6, 7] and len(samples) == 198
    np.testing.assert_array_equal(samples.counts, np.delete(counts, [5, 6], axis=0))
    expected = np.array([float(f"{d:.5f}") for d in np.delete(distances, [5, 6])]) * 1e-3
    assert samples.distances.tobytes() == expected.tobytes()


def test_rows_beyond_the_limits_are_found_across_blocks_of_rows(tmp_path, mc70, monkeypatch):
    path = tmp_path / "seed.txt"
    path.write_text(SEED_TABLE + SEED_TABLE.split("\n", 1)[1])
    monkeypatch.setattr(samples_module, "_LIMIT_ROWS", 3)
    samples = load_samples(path, mc70)
    assert samples.rows.tolist() == [1, 2, 3, 5, 6, 7, 8, 10]
    assert [w.split(": ")[0] for w in samples.warnings] == [f"{path}:5", f"{path}:10"]
    assert all("q1 = 84163000 counts" in w for w in samples.warnings)
