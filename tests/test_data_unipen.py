"""UniPen reader: small fixtures (good and malformed) and the real shared copy."""

from __future__ import annotations

import time

import numpy as np
import pytest
from assocvae import data

DATA_FILE = """\
.VERSION 1.0
.COMMENT a data file: header, then pen data
.COORD X Y T
.POINTS_PER_SECOND 100
.WRITER_ID w1
.PEN_UP
.PEN_DOWN
0 0 10
1 1 20
2 2 30
.PEN_UP
5 5 40
6 6 50
.PEN_DOWN
10 0 60
11 0 70
12 0 80
13 0 90
.PEN_DOWN
.PEN_DOWN
20 20 100
21 21 110
"""


def write_copy(tmp_path, segment_text, data_text=DATA_FILE, doc_text=".DATA_SOURCE test\n.COORD X Y T\n"):
    root = tmp_path / "unipen"
    (root / "data" / "1a" / "abc").mkdir(parents=True)
    (root / "include" / "abc" / "data").mkdir(parents=True)
    (root / "include" / "abc" / "abc.doc").write_text(doc_text)
    (root / "include" / "abc" / "data" / "f.dat").write_text(".INCLUDE abc/abc.doc\n" + data_text)
    seg = root / "data" / "1a" / "abc" / "f.dat"
    seg.write_text(".VERSION 1.0\n.INCLUDE abc/data/f.dat\n" + segment_text)
    return root, seg


def test_components_ranges_and_columns(tmp_path):
    # components: 0 = first PEN_DOWN (3 pts), 1 = PEN_UP (2), 2 = PEN_DOWN (4), 3 = last PEN_DOWN (2);
    # empty blocks are not counted.
    root, _ = write_copy(
        tmp_path,
        '.SEGMENT CHARACTER 0 ? "1"\n'
        '.SEGMENT CHARACTER 0-2 OK "4"\n'
        '.SEGMENT CHARACTER 0:1-2:2 ? "7"\n'
        '.SEGMENT CHARACTER 3,2:1-2:3 ? "\\""\n'
        ".SEGMENT CHARACTER 3\n",  # unlabelled: skipped
    )
    s = data.load_unipen(root, ("1a",))
    assert [x.label for x in s] == ["1", "4", "7", '"']
    assert all(x.writer == "abc/w1" and x.split == "1a" and x.rate == 100.0 for x in s)
    np.testing.assert_array_equal(s[0].strokes[0], [[0, 0], [1, 1], [2, 2]])
    assert s[1].num_strokes == 2  # the pen-up component is skipped
    np.testing.assert_array_equal(s[1].strokes[1][:, 0], [10, 11, 12, 13])
    np.testing.assert_array_equal(s[2].strokes[0], [[1, 1], [2, 2]])
    np.testing.assert_array_equal(s[2].strokes[1], [[10, 0], [11, 0], [12, 0]])
    np.testing.assert_array_equal(s[3].strokes[0], [[20, 20], [21, 21]])
    np.testing.assert_array_equal(s[3].strokes[1][:, 0], [11, 12, 13])
    assert s[0].origin.endswith("f.dat:3")


def test_crlf_and_start_set(tmp_path):
    text = DATA_FILE + ".START_SET second\n.PEN_DOWN\n7 7 1\n8 8 2\n"
    root, seg = write_copy(tmp_path, '.SEGMENT CHARACTER 0 ? "a"\n', data_text=text.replace("\n", "\r\n"))
    s = data.load_unipen(root, ("1a",))
    np.testing.assert_array_equal(s[0].strokes[0], [[7, 7], [8, 8]])  # counter reset by .START_SET


def test_declared_keyword_is_accepted(tmp_path):
    text = ".KEYWORD .MY_KEY [S] my own keyword\n.MY_KEY value\n" + DATA_FILE
    root, _ = write_copy(tmp_path, '.SEGMENT CHARACTER 0 ? "a"\n', data_text=text)
    assert len(data.load_unipen(root, ("1a",))) == 1


@pytest.mark.parametrize(
    "segment, data_text, match",
    [
        ('.SEGMENT CHARACTER 9 ? "a"\n', DATA_FILE, r"f\.dat:3: component range out of bounds"),
        ('.SEGMENT CHARACTER 0:7-0 ? "a"\n', DATA_FILE, "point index out of bounds"),
        ('.SEGMENT CHARACTER 1 ? "a"\n', DATA_FILE, "empty strokes"),
        ('.SEGMENT CHARACTER 2-1 ? "a"\n', DATA_FILE, "decreasing component range"),
        ('.SEGMENT CHARACTER x-y ? "a"\n', DATA_FILE, "bad segment delineation"),
        ('.SEGMENT CHARACTER 0 ? "a\n', DATA_FILE, "unterminated segment label"),
        ('.SEGMENT CHARACTER 0 ? "a"\n', DATA_FILE.replace("1 1 20", "1 1"), r"f\.dat:\d+: wrong point count"),
        ('.SEGMENT CHARACTER 0 ? "a"\n', DATA_FILE.replace("1 1 20", "1 x 20"), "expected a finite number"),
        ('.SEGMENT CHARACTER 0 ? "a"\n', DATA_FILE.replace("1 1 20", "1 nan 20"), "expected a finite number"),
        ('.SEGMENT CHARACTER 0 ? "a"\n', ".INCLUDE abc/data/f.dat\n" + DATA_FILE, "nested deeper than 16"),
        ('.SEGMENT CHARACTER 0 ? "a"\n', ".BOGUS 1\n" + DATA_FILE, r"f\.dat:2: unknown keyword \.BOGUS"),
        ('.SEGMENT CHARACTER 0 ? "a"\n', ".INCLUDE abc/nothere.doc\n" + DATA_FILE, "missing include 'abc/nothere.doc'"),
    ],
)
def test_malformed_input_names_file_and_line(tmp_path, segment, data_text, match):
    root, _ = write_copy(tmp_path, segment, data_text=data_text)
    with pytest.raises(ValueError, match=match):
        data.load_unipen(root, ("1a",))


def test_bad_arguments(tmp_path):
    with pytest.raises(FileNotFoundError):
        data.load_unipen(tmp_path)
    with pytest.raises(TypeError):
        data.load_unipen(3)
    root, _ = write_copy(tmp_path, '.SEGMENT CHARACTER 0 ? "a"\n')
    with pytest.raises(FileNotFoundError, match="no such UniPen category"):
        data.load_unipen(root, ("1z",))
    with pytest.raises(ValueError):
        data.load_unipen(root, ("../x",))


def test_parse_text_directly(tmp_path):
    root, _ = write_copy(tmp_path, "")
    s = data.parse_unipen('.INCLUDE abc/data/f.dat\n.SEGMENT CHARACTER 3 ? "z"\n', "mem", root / "include")
    assert s[0].label == "z" and s[0].origin == "mem:2"


def test_real_copy_counts(unipen_root):
    t = time.perf_counter()
    samples = data.load_unipen(unipen_root)
    elapsed = time.perf_counter() - t
    assert len(samples) == 92_992
    counts = {c: sum(s.split == c for s in samples) for c in ("1a", "1b", "1c")}
    assert counts == {"1a": 14_321, "1b": 23_265, "1c": 55_406}
    single = data.single_stroke(samples)
    # 66,495 one-stroke samples ("about 66,600" in the data README), less 44 dots
    assert len(single) == 66_451
    assert all(np.ptp(s.strokes[0], axis=0).max() > 0 for s in single)
    assert len({s.writer for s in samples}) > 100
    assert all("/" in s.writer for s in samples[:100])
    assert elapsed < 10.0, f"loading took {elapsed:.1f} s"


def test_real_copy_thread_independent(unipen_root):
    a = data.load_unipen(unipen_root, ("1a",), threads=1)
    b = data.load_unipen(unipen_root, ("1a",), threads=2)
    assert [x.label for x in a] == [x.label for x in b]
    assert all(np.array_equal(x.strokes[0], y.strokes[0]) for x, y in zip(a[:500], b[:500]))


def test_real_copy_upright(unipen_root):
    # Digits 1 and 7 start near the top: with y up the first point is above the last one.
    s = [x for x in data.single_stroke(data.load_unipen(unipen_root, ("1a",))) if x.label in "17"]
    up = np.mean([x.strokes[0][0, 1] > x.strokes[0][-1, 1] for x in s])
    assert up > 0.8


def test_shared_include_parsed_once_gives_same_result(tmp_path):
    # the same data file included from two categories (the engine caches it)
    root, seg = write_copy(tmp_path, '.SEGMENT CHARACTER 0 ? "1"\n.SEGMENT CHARACTER 2 ? "2"\n')
    (root / "data" / "1b" / "abc").mkdir(parents=True)
    (root / "data" / "1b" / "abc" / "g.dat").write_text(
        '.VERSION 1.0\n.INCLUDE abc/data/f.dat\n.SEGMENT CHARACTER 3 ? "Z"\n.SEGMENT CHARACTER 0-2 ? "A"\n'
    )
    both = data.load_unipen(root, ("1a", "1b"))
    assert [s.label for s in both] == ["1", "2", "Z", "A"]
    single = data.parse_unipen((root / "data" / "1b" / "abc" / "g.dat").read_text(), "g", root / "include")
    for a, b in zip(both[2:], single):
        assert a.writer.endswith(b.writer.split("/")[-1]) and a.rate == b.rate
        assert all(np.array_equal(x, y) for x, y in zip(a.strokes, b.strokes))


def test_single_stroke_leaves_out_dots():
    def sample(*strokes):
        return data.Sample("i", "w", tuple(np.asarray(p, dtype=float) for p in strokes), "unipen")

    letter = sample([[0, 0], [1, 2], [2, 0]])
    dot = sample([[5, 5]])
    still = sample([[5, 5], [5, 5], [5, 5]])
    two = sample([[0, 0], [1, 1]], [[2, 2], [3, 3]])
    assert data.single_stroke([letter, dot, still, two]) == [letter]
