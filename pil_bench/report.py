"""Tables: the summary of one run for the terminal, and Markdown tables for reports."""

from __future__ import annotations

from pathlib import Path

from rich.table import Table


def _fmt(v, digits=4) -> str:
    if v is None:
        return "-"
    try:
        return f"{v:.{digits}g}"
    except (TypeError, ValueError):
        return str(v)


def summary(info: dict, run_dir: Path) -> dict:
    """What pil-run says at the end of a run, as data: the run's run.json (``info``) boiled down
    to how it ended, who was flown and its figures. ``pil-run --json`` prints it as it is; the
    table and the lines on the terminal are rendered from it (``summary_lines``)."""
    m, tm = info.get("metrics", {}), info.get("timing", {})
    reported = info.get("controller", {}).get("reported")
    ap = info.get("autopilot", {})
    return {
        "run_dir": str(run_dir), "status": info["status"], "reason": info["reason"],
        "steps_flown": info.get("rows", 0), "steps": info.get("steps"),
        "scenario": info["scenario"]["name"], "controller": info["controller"]["name"],
        "param_set": info["controller"].get("param_set"), "rate_hz": info.get("rate_hz"),
        "seed": info.get("seed"),
        "autopilot": {"profile": ap.get("profile", "pil"), "external": ap.get("external"),
                      "pid": ap.get("pid"), "where": ap.get("where"),
                      # what it says it is: STATUSTEXT "pil-fw <controller> <set> <impl>", or
                      # (--autopilot px4) its HEARTBEAT's autopilot
                      "reports": (reported.get("statustext") or reported.get("autopilot")
                                  or "no identity")
                      if isinstance(reported, dict) else reported,
                      "impl": ((reported.get("identity") or {}).get("impl")
                               if isinstance(reported, dict) else None)},
        "ise": m.get("ise", {}), "iadu": m.get("iadu", {}),
        "iadu_signal": m.get("iadu_signal"), "rtt_ms": tm.get("rtt_ms", {}),
        "misses": tm.get("misses", 0), "retries": tm.get("retries", 0),
        "flood": tm.get("flood"),
        "steps_per_s": tm.get("steps_per_s"),
    }


def autopilot_line(s: dict) -> str:
    """Which autopilot a run flew, in one line: the loopback one (its implementation and
    process) or an external one (where); its profile named unless it is ``pil``."""
    ap = s["autopilot"]
    profile = ap.get("profile", "pil")
    head = "autopilot" if profile == "pil" else f"autopilot ({profile})"
    if ap["external"]:
        said = f"; it reports {ap['reports']!r}" if ap["reports"] else ""
        return f"{head}: external, on {ap['where']}{said}"
    who = f"loopback, {ap['impl']}" if ap["impl"] else "loopback"
    if not ap["pid"]:
        return f"{head}: {who}, not started ({ap['where']})"
    if ap["where"].startswith(("inproc", "direct")):  # the endpoint is an object of the bench
        return f"{head}: {who}, inside the bench's process {ap['pid']} ({ap['where']})"
    return f"{head}: {who}, process {ap['pid']} started by the bench, over {ap['where']}"


def summary_table(s: dict) -> Table | None:
    """The figures of a run (None when nothing was flown: there are none)."""
    if not s["steps_flown"]:
        return None
    table = Table(title=f"{Path(s['run_dir']).name}  [{s['status']}]", show_header=True)
    table.add_column("figure")
    table.add_column("value", justify="right")
    for axis, v in s["ise"].items():
        table.add_row(f"ISE {axis} (eq. 86), m^2 s", _fmt(v))
    for u, v in s["iadu"].items():
        table.add_row(f"IADU {u} (eq. 87, {s['iadu_signal'] or ''})", _fmt(v))
    rtt = s["rtt_ms"]
    for k in ("p50", "p99", "max"):
        if k in rtt:
            table.add_row(f"round trip {k}, ms", _fmt(rtt[k], 3))
    table.add_row("deadline misses", str(s["misses"]))
    flood = s["flood"] or {}
    if flood.get("flooded"):
        most = flood["by"][0] if flood["by"] else {"source": "?", "count": 0}
        table.add_row("link flooded: units refused / heard",
                      f"{flood['refused']} / {flood['heard']}")
        table.add_row("  most from", f"{most['source']} ({most['count']})")
    table.add_row("lockstep retries", str(s["retries"]))
    table.add_row("steps / s (wall)", _fmt(s["steps_per_s"], 5))
    return table


def markdown_table(header: list, rows: list) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
