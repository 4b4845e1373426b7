"""`snake-track`: measure the robot from a video of the bed, or calibrate the camera.

    snake-track VIDEO --setup tracking.yaml --out DIR [--json] [--period S] [--start S]
                [--motion-diagram FIG.png --every S] [--quiet]
    snake-track calibrate IMAGES... --out cam.yaml [--board 7x5] [--square-m S]
                [--marker-m S] [--dictionary NAME]

Bad arguments, a setup that is refused, a video that cannot be read, bed markers never all
seen, a missing frame rate: one line naming what and what is allowed, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from snake_control.tracking.calibrate import CalibrationError, calibrate_charuco
from snake_control.tracking.calibration import load_calibration, write_calibration
from snake_control.tracking.figures import plot_motion_diagram, plot_track, snapshot_indices
from snake_control.tracking.measure import MeasureError, measure
from snake_control.tracking.setup_file import SetupError, TrackingSetup, load_setup
from snake_control.tracking.track import FrameTrack, RobotTracker
from snake_control.tracking.track_csv import write_track_csv
from snake_control.tracking.video import VideoError, VideoFile

# the project's CLI conventions, shared with snake-sim: a bad argument is one line, exit 2
from snake_sim.cli_args import Parser, positive

SETUP_FILE = "tracking.yaml"
#: Seconds between progress lines on stderr.
PROGRESS_EVERY_S = 2.0


def _board(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        cols, rows = (int(p) for p in parts)
    except ValueError:
        cols = rows = 0
    if len(parts) != 2 or cols < 3 or rows < 3:
        raise argparse.ArgumentTypeError(f"--board = {text!r}: allowed is COLSxROWS of "
                                         "squares, each >= 3, e.g. 7x5")
    return cols, rows


def build_parser() -> argparse.ArgumentParser:
    from snake_sim.params import RobotParams

    p = Parser(prog="snake-track", description=__doc__.splitlines()[0],
                epilog="snake-track calibrate --help: the camera calibration")
    p.add_argument("video", type=Path, metavar="VIDEO", help="a video of the bed")
    p.add_argument("--setup", type=Path, default=None,
                   help=f"tracking setup YAML (default: the package's config/{SETUP_FILE})")
    p.add_argument("--out", type=Path, required=True, help="output directory: track.csv, "
                   "track.png")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.add_argument("--period", type=positive("--period", "s"), default=RobotParams().period,
                   help=f"the gait's period in s (default {RobotParams().period:g})")
    p.add_argument("--start", type=positive("--start", "s", True), default=None,
                   help="the gait's start in the video, s (default: the first motion)")
    p.add_argument("--motion-diagram", type=Path, default=None, metavar="FIG.png",
                   help="write the motion diagram (Fig. 11's form)")
    p.add_argument("--every", type=positive("--every", "s"), default=10.0,
                   help="s between the motion diagram's snapshots (default 10)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return p


def build_calibrate_parser() -> argparse.ArgumentParser:
    p = Parser(prog="snake-track calibrate",
                description="Calibrate the camera from images of a ChArUco board")
    p.add_argument("images", type=Path, nargs="+", metavar="IMAGES")
    p.add_argument("--out", type=Path, required=True, help="calibration YAML to write")
    p.add_argument("--board", type=_board, default=(7, 5), help="squares COLSxROWS (7x5)")
    p.add_argument("--square-m", type=positive("--square-m", "m"), default=0.03,
                   help="printed square side in m (0.03)")
    p.add_argument("--marker-m", type=positive("--marker-m", "m"), default=0.022,
                   help="printed marker side in m (0.022)")
    p.add_argument("--dictionary", default="DICT_4X4_50", help="the board's ArUco dictionary")
    return p


def _say(text: str) -> None:
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def track_video(video: Path, setup: TrackingSetup,
                quiet: bool = False) -> tuple[list[FrameTrack], RobotTracker]:
    """Every frame's FrameTrack and the tracker (its bed mapping); VideoError, MeasureError."""
    calibration = load_calibration(setup.camera) if setup.camera else None
    source = VideoFile(video)
    tracker = RobotTracker(setup, calibration)
    tracks: list[FrameTrack] = []
    last_say = time.monotonic()

    def progress(index: int, t: float) -> None:
        total = f"/{source.frame_count}" if source.frame_count else ""
        done = sum(1 for f in tracks if f.com is not None)
        _say(f"snake-track: frame {index + 1}{total} (t = {t:.1f} s), {done} tracked")

    try:
        frame = None
        for frame in source.frames():
            tracks.append(tracker.track(frame.image, frame.t))
            if not quiet and time.monotonic() - last_say >= PROGRESS_EVERY_S:
                last_say = time.monotonic()
                progress(frame.index, frame.t)
        if not quiet and frame is not None:  # the last line says how the whole video went
            progress(frame.index, frame.t)
    finally:
        source.close()
    if tracker.bed is None:
        raise MeasureError(f"bed markers {sorted(setup.bed_markers)} are never all seen in "
                           f"one frame of {video}: no bed frame; allowed is a video where all "
                           "are seen at least once")
    return tracks, tracker


def _snapshots(video: Path, tracks: Sequence[FrameTrack], start: float,
               every: float) -> list[tuple[float, np.ndarray, FrameTrack]]:
    """The frames nearest start, start + every, ... (read again: decoding only)."""
    wanted = set(snapshot_indices([f.t for f in tracks], start, every))
    out = []
    source = VideoFile(video)
    try:
        for frame in source.frames():
            if frame.index in wanted:
                out.append((tracks[frame.index].t, frame.image.copy(), tracks[frame.index]))
            if frame.index >= max(wanted):
                break
    finally:
        source.close()
    return out


def run_track(args: argparse.Namespace) -> int:
    from snake_control import resources

    try:
        path = args.setup or resources.config_file(SETUP_FILE, "--setup FILE")
    except resources.ResourceError as exc:
        raise SetupError(str(exc)) from None
    setup = load_setup(path)
    tracks, tracker = track_video(args.video, setup, args.quiet)
    result = measure(tracks, args.period, args.start)
    args.out.mkdir(parents=True, exist_ok=True)
    write_track_csv(tracks, args.out / "track.csv")
    speed = (f"{result.speed_m_s * 100:+.3f} cm/s" if result.speed_m_s is not None
             else f"no speed ({result.why})")
    plot_track(tracks, setup, args.out / "track.png", f"{args.video.name}: {speed}")
    if args.motion_diagram and tracker.bed is not None:
        snaps = _snapshots(args.video, tracks, result.start_s, args.every)
        plot_motion_diagram(snaps, tracker.bed, setup, result.start_s, args.motion_diagram)
    summary: dict[str, object] = {"frames": result.frames, "tracked": result.tracked,
               "speed_m_s": result.speed_m_s, "distance_m": result.distance_m,
               "duration_s": result.duration_s, "start_s": result.start_s,
               "period_s": args.period}
    if result.why:
        summary["why"] = result.why
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{args.video.name}: {result.tracked} of {result.frames} frames tracked; speed "
              f"{speed} from t = {result.start_s:.2f} s; wrote {args.out / 'track.csv'}")
    return 0


def run_calibrate(args: argparse.Namespace) -> int:
    result = calibrate_charuco(args.images, args.board, args.square_m, args.marker_m,
                               args.dictionary)
    write_calibration(result.calibration, args.out,
                      f"# snake-track calibrate: {result.images_used} of {len(args.images)} "
                      f"images, RMS reprojection error {result.rms_px:.3f} px")
    print(f"calibrated from {result.images_used} of {len(args.images)} images: RMS "
          f"reprojection error {result.rms_px:.3f} px; wrote {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    calibrating = bool(args_list) and args_list[0] == "calibrate"
    parser = build_calibrate_parser() if calibrating else build_parser()
    args = parser.parse_args(args_list[1:] if calibrating else args_list)
    try:
        return run_calibrate(args) if calibrating else run_track(args)
    except (SetupError, VideoError, MeasureError, CalibrationError) as err:
        parser.exit(2, f"{parser.prog}: error: {err}\n")


if __name__ == "__main__":
    sys.exit(main())
