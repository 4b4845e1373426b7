"""The live tracker's bookkeeping: a file's frames paced and dropped, the diagnostics' counts."""

from __future__ import annotations

import pytest

from snake_control.tracking.live import LOST_AFTER_S, LiveStats, late_by, should_drop


def test_a_frame_is_due_at_the_plays_start_plus_its_timestamp() -> None:
    assert late_by(1.0, start_wall=100.0, now_wall=100.5) == pytest.approx(-0.5)
    assert late_by(1.0, start_wall=100.0, now_wall=101.2) == pytest.approx(0.2)
    interval = 1 / 30
    assert not should_drop(0.5 * interval, interval)  # a little late: still tracked
    assert should_drop(1.5 * interval, interval)  # a frame behind: dropped


def test_the_frame_rate_counts_the_last_two_seconds() -> None:
    stats = LiveStats()
    for k in range(100):  # 20 Hz for 5 s
        stats.tracked(k * 0.05, 6, True, k + 1)
    assert stats.frame_rate_hz(99 * 0.05) == pytest.approx(20.0, rel=1e-6)
    assert stats.frames == 100 and stats.bed_frames == 100
    assert stats.frame_rate_hz(60.0) == 0.0  # nothing for a minute


def test_the_summary_says_lost_bed_unknown_and_ended() -> None:
    stats = LiveStats()
    assert stats.summary(0.0)[0] == 1 and "bed markers" in stats.summary(0.0)[1]
    stats.tracked(10.0, 6, True, 1)
    assert stats.summary(10.0) == (0, "tracking")
    stats.tracked(10.5, 4, False, 2)
    assert stats.summary(10.5) == (0, "tracking")  # half a second without: not lost yet
    assert stats.summary(10.0 + LOST_AFTER_S + 0.1)[0] == 1
    assert stats.robot_lost(10.0 + LOST_AFTER_S + 0.1)
    stats.drop()
    assert stats.dropped == 1
    stats.ended = "the video v.avi ended"
    assert stats.summary(11.0) == (2, "the video v.avi ended")
