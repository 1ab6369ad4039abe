"""pil-plot: one run's figures, without a comparison: the trajectory against its reference,
the tracking errors, attitudes, controls, motor commands, wind and disturbances, and the link's
round trips and misses over time (pil_bench.figures; a study's report draws its own list).

    pil-plot runs/20261217-101500-scenario2-fcs1-udp/            # into its figures/
    pil-plot runs/<run>/ --out /tmp/look
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

# (file, drawing, title): each figure of one run, in the order printed
FIGURES = [("trajectory_3d.png", "trajectory_3d", "trajectory against the reference"),
           ("xy_plane.png", "xy_plane", "x-y plane against the reference"),
           ("positions.png", "positions", "positions against the reference"),
           ("tracking_errors.png", "tracking_errors", "tracking errors (vehicle - reference)"),
           ("attitudes.png", "attitudes", "attitude (ZYX Euler angles)"),
           ("controls.png", "controls", "controls: thrust and torques"),
           ("motors.png", "motors", "motor commands"),
           ("wind.png", "wind", "wind velocity (NED)"),
           ("disturbances.png", "disturbances", "disturbances applied to the plant"),
           ("link.png", "link_timing", "link: round trips, lateness, misses and re-sends")]


def plot_run(run_dir: Path, out: Path) -> list[Path]:
    """Draw every figure of one run into ``out``; the paths drawn (a figure whose columns the
    run lacks is not drawn)."""
    return list(each_figure(run_dir, out))


def each_figure(run_dir: Path, out: Path):
    """plot_run's figures, each path given once it is drawn: an interrupted pil-plot says
    which it drew."""
    from . import figures
    from .runs import load_run

    r = load_run(run_dir)
    runs = [(r.label, r.cols)]
    name = f"{r.scenario} {r.label} {r.rate:g} Hz"
    for file, fn, title in FIGURES:
        path = getattr(figures, fn)(runs, out / file, f"{name}: {title}")
        if path is not None:
            yield path


def main(argv: list[str] | None = None) -> int:
    from rich.console import Console

    from . import options
    from .errors import BenchError
    from .recorder import make_folder
    from .stop import signal_status, signals_stop_the_run

    console = Console(stderr=True)
    p = argparse.ArgumentParser(prog="pil-plot", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", type=Path, help="a run folder (with run.json)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for the figures (default: the run folder's figures/)")
    a = p.parse_args(argv)
    drawn = []
    out = a.out or a.run / "figures"
    try:
        # Ctrl-C, SIGTERM, SIGHUP: one line and 128 + N, as pil-run (one ignored stays ignored)
        with signals_stop_the_run():
            if not (a.run / "run.json").is_file():
                raise BenchError(f"{a.run}: not a run folder (no run.json)")
            if not _rows(a.run):
                raise BenchError(f"{a.run}: nothing to draw, the run flew no step")
            make_folder(out)
            for path in each_figure(a.run, out):
                drawn.append(path)  # before it is printed: a Ctrl-C between counts it
                print(path, flush=True)
    except BenchError as err:
        options.error(console, f"pil-plot: {err}")
        return 2
    except KeyboardInterrupt as sig:
        options.error(console, f"pil-plot: interrupted; {len(drawn)} figures drawn"
                               + (f" in {out} (listed above)" if drawn else ""))
        return signal_status(getattr(sig, "signum", None) or signal.SIGINT)
    return 0


def _rows(run_dir: Path) -> int:
    """Steps on disk (0 for a folder without a step file)."""
    from .recorder import read_steps

    try:
        return len(read_steps(run_dir, ["t"])["t"])
    except FileNotFoundError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
