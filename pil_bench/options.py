"""Command-line pieces shared by pil-run, pil-sweep and the studies' commands: one-line
errors, option types that refuse bad input by name."""

from __future__ import annotations

import argparse

from .errors import ConfigError

# pil-run --pace: bench.run's pacing (docs/link.md, "Pacing"); here, so that --help imports no
# numerics
PACES = ("lockstep", "realtime")
# pil-run --autopilot: the profiles of pil_bench/autopilot/, one module each of that name
AUTOPILOTS = ("pil", "px4")
# pil-compare and pil-sweep --link: the links on which the bench flies its own loopback autopilot
# with no option more; tcp needs --autopilot px4 and qemu --firmware qemu, which they do not have
FLEET_LINKS = ("inproc", "direct", "udp", "serial")


def error(console, text: str) -> None:
    """A refusal or failure for the user: one line, whatever the terminal's width."""
    console.print(text, style="bold red", markup=False, highlight=False, soft_wrap=True)


def add_set_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario value, VALUE in TOML syntax (repeatable; e.g. "
                        "--set wind.w20=30 --set sensors.velocity.enabled=true)")


def params(items: list[str]) -> dict:
    out = {}
    for text in items:
        key, sep, value = text.partition("=")
        try:
            if not sep:
                raise ValueError
            out[key.strip()] = float(value)
        except ValueError:
            raise ConfigError("--param", f"expected NAME=NUMBER, got {text!r}") from None
    return out


def add_jobs_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--jobs", type=jobs, default=1,
                   help=what + "; on a dask LocalCluster of that many worker processes")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="on the workers of this running dask scheduler instead of --jobs "
                        "(each needs pil-bench installed, the same version)")


def add_figures_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-figures", action="store_true",
                   help="tables.json and report.md alone, no figures (drawing them is most of "
                        "a short comparison's time)")


def jobs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def rates(text: str) -> list[float]:
    """--rates: comma-separated control rates, each checked."""
    from .scenario import check_rate

    out = []
    for item in text.split(","):
        try:
            out.append(check_rate(float(item), "--rates"))
        except ValueError:
            raise ConfigError("--rates", f"{item!r} is not a number") from None
    return out


def is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def seeds(text: str) -> list[int | None]:
    """--seeds: comma-separated run seeds, None for 'scenario' (each scenario's own)."""
    return [None if t == "scenario" else _seed(t) for t in text.split(",")]


def _seed(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ConfigError("--seeds", f"expected integers or 'scenario', got {text!r}") from None
