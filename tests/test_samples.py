import numpy as np
import pytest

from planecal_core import SampleWriter, load_samples
from planecal_core.errors import InputError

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
