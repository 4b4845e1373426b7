"""snake-virtual-uno: the compiled firmware in simavr as a stand-in Uno, on a pseudo-terminal.

Runs firmware/harness/fil_harness.c throttled to real time with the Uno's UART0 on a pty and the
three ITV regulators simulated (PWM -> RC + LM358 -> first-order lag -> 1-5 V monitor on A0-A2;
the time constant, full scale and monitor range come from the hardware profile). Prints the
pty's path alone on the first line of stdout, then runs until SIGINT or SIGTERM (exit 0); the
harness is stopped by its pid. Everything else goes to stderr. No ROS.

The firmware image and the harness are found, or built, in this order (stderr says which):
  --firmware ELF / --harness PATH, if given;
  a source checkout: `make -C firmware` there (incremental; the build for the profile's clamp);
  an installed copy: the ELF shipped in share/snake_control/firmware/ by `pip install`;
  else built from the firmware sources shipped there into a cache directory
  ($XDG_CACHE_HOME/snake_control, default ~/.cache/snake_control), once.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from snake_control import resources
from snake_control.hardware import profile as hardware_profile

PROG = "snake-virtual-uno"
#: Debian packages the build needs (scripts/setup installs them).
APT_HINT = ("apt-get install gcc-avr avr-libc binutils-avr arduino-core-avr libsimavr-dev "
            "libelf-dev make gcc")
#: The simavr harness prints its pty within this time, or the start failed.
START_TIMEOUT_S = 30.0


class VirtualUnoError(Exception):
    """Something the virtual Uno needs is missing; one line saying what and how to fix it."""


@dataclass(frozen=True)
class FirmwareBuild:
    """The firmware build whose clamp and scale match a profile (firmware/Makefile's variables)."""

    regulator: str          # REGULATOR=...
    full_scale_kpa: int
    max_pressure_kpa: int

    @property
    def make_vars(self) -> list[str]:
        return [f"REGULATOR={self.regulator}", f"FULL_SCALE_KPA={self.full_scale_kpa}",
                f"MAX_PRESSURE_KPA={self.max_pressure_kpa}"]

    @property
    def build_dir(self) -> str:
        """The Makefile's own directory for the two shipped regulators, else a named one."""
        if (self.regulator, self.full_scale_kpa, self.max_pressure_kpa) == ("itv2050", 900, 650):
            return "build"
        if (self.regulator, self.full_scale_kpa, self.max_pressure_kpa) == ("itv2010", 100, 100):
            return "build-itv2010"
        return f"build-{self.full_scale_kpa}kpa-{self.max_pressure_kpa}kpa"

    @property
    def shipped(self) -> Path:
        """Where an install ships this build's ELF (setup.py), relative to share/snake_control."""
        if self.build_dir == "build":
            return resources.FIRMWARE_SHARE
        return Path("firmware") / self.build_dir / "snake_firmware.elf"


def firmware_build_for(profile: hardware_profile.HardwareProfile) -> FirmwareBuild:
    """The build whose READY max_signal the bridge accepts for `profile`: the same full scale
    and the profile's highest setpoint as the clamp (PROTOCOL.md, 'Firmware build against
    hardware profile')."""
    full = round(profile.full_scale_pa / 1000)
    top = round(profile.max_setpoint_pa / 1000)
    regulator = "itv2010" if (full, top) == (100, 100) else "itv2050"
    return FirmwareBuild(regulator, full, top)


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "snake_control"


@contextlib.contextmanager
def make_lock() -> Iterator[None]:
    """One firmware make at a time on this machine (a lock file in the cache): two runs
    started together on first use would otherwise build the same objects at once."""
    path = cache_dir() / "make.lock"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(path, "a")  # noqa: SIM115 - closed below, after the lock is dropped
    except OSError:  # no writable cache: build without the guard
        yield
        return
    with handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield


def _make(directory: Path, args: Sequence[str]) -> None:
    if shutil.which("make") is None:
        raise VirtualUnoError(f"make not found; {APT_HINT}")
    cmd = ["make", "-s", "-C", str(directory), *args]
    with make_lock():
        out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        last = (out.stderr.strip() or out.stdout.strip()).splitlines()[-1:] or ["(no output)"]
        raise VirtualUnoError(f"{' '.join(cmd)} failed: {last[0]}; is the toolchain installed? "
                              f"({APT_HINT})")


def _shipped_sources() -> Path | None:
    """share/snake_control/firmware of an install, if it holds the Makefile and the sources."""
    for candidate in resources.candidates(Path("firmware") / "Makefile"):
        if candidate.is_file() and (candidate.parent / "harness" / "fil_harness.c").is_file():
            return candidate.parent
    return None


def _source_tree_firmware() -> Path | None:
    root = resources.source_root()
    if root is not None and (root / "firmware" / "Makefile").is_file():
        return root / "firmware"
    return None


def _cache_build(sources: Path) -> Path:
    """A cache directory per version of the shipped sources, so an upgrade rebuilds."""
    digest = hashlib.sha256()
    for file in sorted(sources.rglob("*")):
        if file.is_file() and file.suffix in {".c", ".h", ".ino", ""}:
            digest.update(file.relative_to(sources).as_posix().encode())
            digest.update(file.read_bytes())
    return cache_dir() / f"firmware-{digest.hexdigest()[:12]}"


def find_firmware(build: FirmwareBuild, log: list[str]) -> Path:
    """The firmware ELF for `build`; appends how it was found to `log`."""
    tree = _source_tree_firmware()
    if tree is not None:
        _make(tree, [*build.make_vars, f"BUILD={build.build_dir}", "all"])
        elf = tree / build.build_dir / "snake_firmware.elf"
        log.append(f"firmware {elf} (source tree, make -C {tree} {' '.join(build.make_vars)})")
        return elf
    for candidate in resources.candidates(build.shipped):
        if candidate.is_file():
            log.append(f"firmware {candidate} (installed copy)")
            return candidate
    sources = _shipped_sources()
    if sources is None:
        raise VirtualUnoError(
            f"no firmware image for {build.regulator} ({build.full_scale_kpa} kPa full scale, "
            f"clamp {build.max_pressure_kpa} kPa) and no firmware sources in "
            f"{', '.join(str(p.parent) for p in resources.candidates(build.shipped))}; "
            "pass one with --firmware ELF")
    out = _cache_build(sources) / build.build_dir
    _make(sources, [*build.make_vars, f"BUILD={out}", "all"])
    elf = out / "snake_firmware.elf"
    log.append(f"firmware {elf} (built from the installed sources {sources})")
    return elf


def find_harness(log: list[str]) -> Path:
    """The simavr harness binary; appends how it was found to `log`."""
    tree = _source_tree_firmware()
    if tree is not None:
        _make(tree, ["harness"])
        harness = tree / "build" / "fil_harness"
        log.append(f"harness {harness} (source tree, make -C {tree} harness)")
        return harness
    sources = _shipped_sources()
    if sources is None:
        tried = ", ".join(str(p.parent) for p in resources.candidates("firmware/Makefile"))
        raise VirtualUnoError("no simavr harness source (firmware/harness/fil_harness.c) in "
                              f"{tried}; pass a built one with --harness PATH")
    out = _cache_build(sources)
    built = (out / "fil_harness").is_file()
    _make(sources, [f"BUILD={out}", "harness"])
    harness = out / "fil_harness"
    how = "cached" if built else "built on first use"
    log.append(f"harness {harness} ({how} from the installed source {sources})")
    return harness


def harness_command(harness: Path, elf: Path, profile: hardware_profile.HardwareProfile,
                    supply_loss_at: float | None, link: Path | None) -> list[str]:
    """fil_harness's command line: real time, quiet, the profile's regulators."""
    cmd = [str(harness), str(elf), "--realtime", "--quiet",
           "--tau", repr(profile.time_constant_s),
           "--full-scale-pa", repr(profile.full_scale_pa),
           "--monitor-v", f"{profile.monitor_min_v!r},{profile.monitor_max_v!r}"]
    if supply_loss_at is not None:
        cmd += ["--supply-loss-at", repr(supply_loss_at)]
    if link is not None:
        cmd += ["--link", str(link)]
    return cmd


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 1e6:
        raise argparse.ArgumentTypeError(f"{text!r}: allowed seconds from 0 to 1e6")
    return value


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog=PROG, description="The snake firmware in simavr as a virtual Uno on a pseudo-"
        "terminal, with three simulated ITV regulators. Prints the pty path on the first line.")
    parser.add_argument("--profile", type=Path, default=None,
                        help="hardware profile YAML (default: the installed ITV2050 profile)")
    parser.add_argument("--supply-loss-at", type=_seconds, default=None, metavar="SECONDS",
                        help="lose the air supply this many seconds after start: from then on "
                             "the delivered pressures fall to zero whatever is commanded")
    parser.add_argument("--link", type=Path, default=None,
                        help="also make this path a symlink to the pty (a stable port name)")
    parser.add_argument("--firmware", type=Path, default=None, metavar="ELF",
                        help="run this firmware image instead of finding or building one")
    parser.add_argument("--harness", type=Path, default=None, metavar="PATH",
                        help="use this built fil_harness instead of finding or building one")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        profile = hardware_profile.load(args.profile)
        log: list[str] = []
        if args.firmware is not None:
            elf = resources.check_readable(args.firmware, "firmware", "--firmware ELF")
            log.append(f"firmware {elf} (--firmware)")
        else:
            elf = find_firmware(firmware_build_for(profile), log)
        if args.harness is not None:
            harness = resources.check_readable(args.harness, "harness", "--harness PATH")
            log.append(f"harness {harness} (--harness)")
        else:
            harness = find_harness(log)
    except (hardware_profile.ProfileError, resources.ResourceError, VirtualUnoError) as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2
    for line in log:
        print(f"{PROG}: {line}", file=sys.stderr)
    if stop.is_set():  # a signal while building: nothing started, nothing to stop
        return 0
    print(f"{PROG}: profile {profile.source} ({profile.regulator_model}, time constant "
          f"{profile.time_constant_s:g} s)"
          + (f", supply lost at {args.supply_loss_at:g} s" if args.supply_loss_at is not None
             else ""), file=sys.stderr)
    return run_harness(harness_command(harness, elf, profile, args.supply_loss_at, args.link),
                       stop)


def run_harness(cmd: list[str], stop: threading.Event) -> int:
    """Start the harness, print its pty alone on stdout, run until `stop`; 0 if stopped."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, bufsize=1)
    assert proc.stdout is not None
    pty: list[str] = []
    got_pty = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            parts = line.split()
            if not pty and len(parts) == 2 and parts[0] == "pty":
                pty.append(parts[1])
                got_pty.set()
            elif line.strip():
                print(f"{PROG}: harness: {line.rstrip()}", file=sys.stderr)
        got_pty.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        got_pty.wait(START_TIMEOUT_S)
        if not pty:
            print(f"{PROG}: the simavr harness printed no pty (exit code {proc.poll()}): "
                  f"{' '.join(cmd)}", file=sys.stderr)
            return 1
        print(pty[0], flush=True)
        while not stop.is_set():
            if proc.poll() is not None:
                print(f"{PROG}: the simavr harness (pid {proc.pid}) ended by itself with code "
                      f"{proc.returncode}", file=sys.stderr)
                return 1
            stop.wait(0.2)
        return 0
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait()
        reader.join(2)
        print(f"{PROG}: stopped (harness pid {proc.pid}, exit code {proc.returncode})",
              file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
