"""UJI Pen Characters v2 reader and downloader (never touches the network)."""

from __future__ import annotations

import io
import urllib.error

import numpy as np
import pytest
from assocvae import data

GOOD = """// UJI Pen Characters v2 (test fixture)
// comment lines are skipped

WORD A trn_UJI_W01-01
NUMSTROKES 2
POINTS 3 # 10 20 30 40 50 60
POINTS 1 # 7 8
WORD ñ tst_UJI_W02-03
NUMSTROKES 1
  POINTS 2 # 1 2 3 4
"""


def test_parse_utf8_crlf_comments(tmp_path):
    p = tmp_path / "u.txt"
    p.write_bytes(GOOD.replace("\n", "\r\n").encode("utf-8"))
    s = data.load_uji(p)
    assert [x.label for x in s] == ["A", "ñ"]
    assert [x.split for x in s] == ["trn", "tst"]
    assert [x.writer for x in s] == ["UJI_W01", "UJI_W02"]
    assert s[0].num_strokes == 2 and s[0].source == "uji"
    np.testing.assert_array_equal(s[0].strokes[0], [[10, -20], [30, -40], [50, -60]])  # y flipped up
    assert s[1].origin.endswith("u.txt:8")


def test_latin1_fallback(tmp_path):
    p = tmp_path / "u.txt"
    p.write_bytes(GOOD.encode("latin-1"))
    assert data.load_uji(p)[1].label == "ñ"


@pytest.mark.parametrize(
    "text, match",
    [
        (GOOD.replace("POINTS 3 #", "POINTS 4 #"), r"u\.txt:6: wrong point count"),
        (GOOD.replace("NUMSTROKES 1", "NUMSTROKES 2"), "truncated"),
        (GOOD.replace("NUMSTROKES 2", "NUMSTROKES 0"), "empty strokes"),
        (GOOD.replace("POINTS 1 # 7 8", "POINTS 0 #"), "empty strokes"),
        (GOOD.replace("WORD A", "WORT A"), r"u\.txt:4: expected 'WORD"),
        (GOOD.replace("trn_UJI_W01-01", "W01"), "bad sample id"),
        (GOOD.replace("# 7 8", "# 7 x"), "non-numeric"),
        (GOOD.replace("POINTS 1 # 7 8", "PONTS 1 # 7 8"), "expected 'POINTS"),
    ],
)
def test_malformed(tmp_path, text, match):
    p = tmp_path / "u.txt"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=match):
        data.load_uji(p)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        data.load_uji(tmp_path / "none.txt")
    with pytest.raises(TypeError):
        data.load_uji(None)


class _Resp(io.BytesIO):
    def __enter__(self):
        return self

    def __exit__(self, *a):
        self.close()


def test_download_with_local_opener(tmp_path):
    seen = {}

    def opener(url, timeout):
        seen["url"] = url
        return _Resp(GOOD.encode("utf-8"))

    out = data.download_uji(tmp_path, opener=opener)
    assert out.name == "ujipenchars2.txt" and seen["url"] == data.UJI_URL
    assert len(data.load_uji(out)) == 2


def test_download_offline_is_clear(tmp_path):
    def opener(url, timeout):
        raise urllib.error.URLError("no route to host")

    with pytest.raises(ConnectionError, match="offline"):
        data.download_uji(tmp_path / "u.txt", opener=opener)
    assert not (tmp_path / "u.txt").exists()


def test_download_refuses_non_uji(tmp_path):
    with pytest.raises(ValueError):
        data.download_uji(tmp_path / "u.txt", opener=lambda url, timeout: _Resp(b"<html>not found</html>"))
    assert not (tmp_path / "u.txt").exists()
