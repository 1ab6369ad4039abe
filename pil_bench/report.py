"""Tables: the summary of one run for the terminal, and Markdown tables for reports."""

from __future__ import annotations

from rich.table import Table


def _fmt(v, digits=4) -> str:
    if v is None:
        return "-"
    try:
        return f"{v:.{digits}g}"
    except (TypeError, ValueError):
        return str(v)


def summary_table(result) -> Table:
    m, tm = result.metrics, result.timing
    table = Table(title=f"{result.run_dir.name}  [{result.status}]", show_header=True)
    table.add_column("figure")
    table.add_column("value", justify="right")
    for axis, v in m.get("ise", {}).items():
        table.add_row(f"ISE {axis} (eq. 86), m^2 s", _fmt(v))
    for u, v in m.get("iadu", {}).items():
        table.add_row(f"IADU {u} (eq. 87, {m.get('iadu_signal', '')})", _fmt(v))
    rtt = tm.get("rtt_ms", {})
    for k in ("p50", "p99", "max"):
        if k in rtt:
            table.add_row(f"round trip {k}, ms", _fmt(rtt[k], 3))
    table.add_row("deadline misses", str(tm.get("misses", 0)))
    table.add_row("lockstep retries", str(tm.get("retries", 0)))
    table.add_row("steps / s (wall)", _fmt(tm.get("steps_per_s"), 5))
    return table


def markdown_table(header: list, rows: list) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
