"""Progress bars go to stderr and count every item."""

from __future__ import annotations

from app.bench.progress import note, track


def test_track_yields_every_item_and_draws_on_stderr(capsys):
    assert list(track(range(5), "demo")) == [0, 1, 2, 3, 4]
    note("a result line")
    out, err = capsys.readouterr()
    assert out == ""
    assert "demo" in err and "5/5" in err and "a result line" in err
