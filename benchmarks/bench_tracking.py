"""Frames per second of the camera tracking on one core, on a 1280 x 720 video. Prints figures;
asserts nothing.

    python -m benchmarks.bench_tracking [--seconds 10] [--fps 30] [--width 1280 --height 720]
    python -m benchmarks.bench_tracking --accuracy

`--accuracy` prints instead how close `snake-track` comes to the truth on the tests' valve-run
video (tests/support/synthetic_video.valve_run_video): head and tail RMS error, frames tracked,
and the speed against the simulator's own, with the start given and detected.

The video is the tests' synthetic one (tests/support/synthetic_video.py): the simulator's
valve-drive run at 0.55 MPa filmed by an oblique camera, with blur and noise, MJPG in an .avi.
The process is pinned to one core and OpenCV to one thread. Three figures:
decode + track (what `snake-track` and the tracker node do per frame), track alone (frames
decoded beforehand), and track with a whole-frame search in every frame (no search windows
around the robot's last markers). The target is real time at 30 fps. The load average and the
core count are printed with them: on a loaded machine the figures are loaded ones.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from benchmarks import described


def main() -> None:
    p = argparse.ArgumentParser(description=described(__doc__))
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=720)
    p.add_argument("--accuracy", action="store_true", help="the accuracy figures instead")
    args = p.parse_args()
    if args.accuracy:
        accuracy()
        return

    import cv2

    from snake_control.tracking import track
    from snake_control.tracking.setup_file import load_setup
    from snake_control.tracking.video import VideoFile
    from snake_sim.simulate import SAMPLE_DT, run_valves
    from tests.support import synthetic_video as sv

    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory(prefix="bench-tracking-") as tmp:
        d = Path(tmp)
        run = run_valves(0.55, args.seconds, "forward")
        poses = sv.place(run.link_poses, 0.35, 0.3)
        frames = sv.frames_at(poses, SAMPLE_DT, args.fps, 0.0, args.seconds)
        scene = sv.BedScene(sv.oblique_camera(args.width, args.height))
        sv.write_video(d / "bench.avi", scene, frames, args.fps, sv.Effects())
        sv.write_setup(d / "tracking.yaml")
        setup = load_setup(d / "tracking.yaml")

        def decode_and_track(whole_frame: bool = False) -> tuple[float, int]:
            tracker = track.RobotTracker(setup)
            if whole_frame:
                tracker._windows = lambda shape: None  # type: ignore[method-assign]
            source = VideoFile(d / "bench.avi")
            start = time.perf_counter()
            n = tracked = 0
            for f in source.frames():
                tracked += tracker.track(f.image, f.t).com is not None
                n += 1
            source.close()
            return n / (time.perf_counter() - start), tracked

        source = VideoFile(d / "bench.avi")
        images = [(f.image, f.t) for f in source.frames()]
        source.close()
        tracker = track.RobotTracker(setup)
        start = time.perf_counter()
        for image, t in images:
            tracker.track(image, t)
        track_only = len(images) / (time.perf_counter() - start)
        both, tracked = decode_and_track()
        whole, _ = decode_and_track(whole_frame=True)
    print(f"tracking {len(images)} frames of {args.width} x {args.height} "
          f"({args.seconds:g} s at {args.fps:g} fps), one core, OpenCV {cv2.__version__}")
    print(f"  decode + track:          {both:6.1f} fps  ({tracked} frames with both markers)")
    print(f"  track alone:             {track_only:6.1f} fps")
    print(f"  whole-frame search only: {whole:6.1f} fps")
    print(f"  target: {args.fps:g} fps (real time); load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
          + (" (LOADED figures)" if os.getloadavg()[0] > 0.5 * (os.cpu_count() or 1) else ""))


def accuracy() -> None:
    import contextlib
    import io
    import json

    import numpy as np

    from snake_control.tracking import cli
    from snake_control.tracking.track_csv import read_track_csv
    from tests.support import synthetic_video as sv

    def rms_mm(got: list[tuple[float, float] | None], truth: np.ndarray) -> float:
        err = np.array([np.subtract(g, t) for g, t in zip(got, truth, strict=True)
                        if g is not None])
        return float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) * 1000.0

    with tempfile.TemporaryDirectory(prefix="bench-tracking-") as tmp:
        d = Path(tmp)
        case = sv.valve_run_video(d)
        summaries = {}
        for label, extra in (("given", ["--start", str(case.start_s)]), ("detected", [])):
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                cli.main([str(case.video), "--setup", str(case.setup), "--out",
                          str(d / label), "--json", "--quiet", *extra])
            summaries[label] = json.loads(out.getvalue())
        tracks = read_track_csv(d / "given" / "track.csv")
    print(f"valve-run video: {len(tracks)} frames, {summaries['given']['tracked']} with both "
          f"markers ({len(case.hidden_head | case.hidden_tail)} frames have one hidden)")
    print(f"  head RMS error {rms_mm([f.head for f in tracks], case.truth.head):.2f} mm, "
          f"tail {rms_mm([f.tail for f in tracks], case.truth.tail):.2f} mm")
    for label, s in summaries.items():
        print(f"  speed, start {label} ({s['start_s']:.2f} s; true {case.start_s:g} s): "
              f"{s['speed_m_s'] * 100:.4f} cm/s, simulator {case.speed_m_s * 100:.4f} cm/s, "
              f"{(s['speed_m_s'] / case.speed_m_s - 1) * 100:+.2f} %")
    print(f"  load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
