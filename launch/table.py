"""The status table shared by ``kagami up`` and ``kagami status``."""
from __future__ import annotations

COLUMNS = [
    ("service", "SERVICE", "{}"),
    ("state", "STATE", "{}"),
    ("pid", "PID", "{}"),
    ("restarts", "RESTARTS", "{}"),
    ("rate_in_hz", "IN/s", "{:.1f}"),
    ("rate_out_hz", "OUT/s", "{:.1f}"),
    ("dropped", "DROPS", "{}"),
    ("malformed", "BAD", "{}"),
    ("proc_ms_p50", "PROC ms", "{:.2f}"),
    ("latency_ms_p50", "LAT ms", "{:.1f}"),
    ("counters", "COUNTERS", "{}"),
    ("last_error", "LAST ERROR", "{}"),
]


def _cell(fmt: str, value) -> str:
    if value is None or value == "":
        return "-"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def _counters(value) -> str:
    if not isinstance(value, dict):
        return ""
    return " ".join(f"{k}={v:g}" for k, v in value.items() if v)


def render_table(rows: list[dict], max_error: int = 50, max_counters: int = 40) -> str:
    """Rows of status values -> an aligned text table (LAT is capture-to-receive, p50)."""
    cells = [[h for _, h, _ in COLUMNS]]
    for r in rows:
        r = dict(r, counters=_counters(r.get("counters"))[:max_counters])
        line = [_cell(fmt, r.get(key)) for key, _, fmt in COLUMNS]
        line[-1] = line[-1][:max_error]
        cells.append(line)
    widths = [max(len(row[i]) for row in cells) for i in range(len(COLUMNS))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells)
