from __future__ import annotations

import numpy as np
import pytest

from kinetrack.datasets import MotRecords, data_path, read_flo, read_mot, write_flo, write_mot


def test_flo_round_trip_keeps_values_and_unknowns(tmp_path):
    rng = np.random.default_rng(0)
    flow = rng.normal(scale=20, size=(7, 9, 2)).astype(np.float32)
    flow[2, 3] = np.nan
    write_flo(tmp_path / "a.flo", flow)
    back = read_flo(tmp_path / "a.flo")
    assert back.dtype == np.float32 and back.shape == (7, 9, 2)
    assert np.array_equal(back, flow, equal_nan=True)
    raw = np.fromfile(tmp_path / "a.flo", "<f4")
    assert raw[0] == np.float32(202021.25) and raw[3 + 2 * (2 * 9 + 3)] == np.float32(1e10)


def test_flo_errors(tmp_path):
    (tmp_path / "bad.flo").write_bytes(b"\x00" * 20)
    with pytest.raises(ValueError, match="not a .flo file"):
        read_flo(tmp_path / "bad.flo")
    write_flo(tmp_path / "short.flo", np.zeros((4, 4, 2), np.float32))
    data = (tmp_path / "short.flo").read_bytes()
    (tmp_path / "short.flo").write_bytes(data[:-8])
    with pytest.raises(ValueError, match="bytes, expected"):
        read_flo(tmp_path / "short.flo")
    with pytest.raises(ValueError, match=r"shape \(H, W, 2\)"):
        write_flo(tmp_path / "x.flo", np.zeros((4, 4)))


def test_mot_round_trip_converts_frames(tmp_path):
    records = MotRecords.from_arrays(
        [0, 0, 5], [1, 2, 1], [[1.5, 2, 30, 40], [100, 50.25, 10, 20], [3, 4, 5, 6]], [1, 0.5, 1], [[1, 0.9], [1, 0.25], [1, 1]]
    )
    write_mot(tmp_path / "gt.txt", records)
    first = (tmp_path / "gt.txt").read_text().splitlines()[0]
    assert first == "1,1,1.5,2,30,40,1,1,0.9"
    back = read_mot(tmp_path / "gt.txt")
    for name in ("frames", "ids", "boxes", "scores", "extra"):
        assert np.array_equal(getattr(back, name), getattr(records, name)), name
    assert len(back.at_frame(0)) == 2 and len(back.at_frame(1)) == 0


def test_mot_errors(tmp_path):
    (tmp_path / "a.txt").write_text("1,2,3\n")
    with pytest.raises(ValueError, match="at least 7 columns"):
        read_mot(tmp_path / "a.txt")
    (tmp_path / "b.txt").write_text("0,1,1,1,1,1,1\n")
    with pytest.raises(ValueError, match="whole numbers from 1"):
        read_mot(tmp_path / "b.txt")
    with pytest.raises(FileNotFoundError):
        read_mot(tmp_path / "none.txt")
    assert len(read_mot((tmp_path / "empty.txt", (tmp_path / "empty.txt").write_text(""))[0])) == 0


def test_data_root_message_when_unset(monkeypatch):
    monkeypatch.delenv("KINETRACK_DATA", raising=False)
    with pytest.raises(FileNotFoundError, match="KINETRACK_DATA is not set"):
        data_path("flow")


@pytest.mark.real_data
def test_middlebury_grove3_flow_is_read(data_root):
    flow = read_flo(data_root / "flow" / "middlebury" / "Grove3" / "flow10.flo")
    assert flow.shape == (480, 640, 2)
    known = np.isfinite(flow).all(axis=2)
    assert known.mean() > 0.9
    assert 0.5 < np.abs(flow[known]).max() < 50  # Grove3 moves a few pixels, not 1e10


@pytest.mark.real_data
def test_tud_campus_ground_truth_is_read(data_root):
    gt = read_mot(data_root / "mot" / "TUD-Campus" / "gt.txt")
    assert gt.frames.min() == 0 and gt.frames.max() == 70  # 71 frames, 0-based
    assert (gt.boxes[:, 2:] > 0).all() and len(np.unique(gt.ids)) > 1
    det = read_mot(data_root / "mot" / "TUD-Campus" / "det.txt")
    assert (det.ids == -1).all() and (det.scores > 0).all()
