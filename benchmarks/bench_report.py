"""The text report of ``deepguard bench`` (:mod:`bench_guard`'s results side by side)."""

from __future__ import annotations

from typing import Any


def _fmt(row: dict[str, Any], *keys: str) -> str:
    if "skipped" in row or "error" in row:
        return row.get("skipped") or f"ERROR {row['error']}"
    return ", ".join(f"{k} {row[k]}" for k in keys if k in row)


def _loop_lines(loop: dict[str, Any]) -> list[str]:
    """The loop rows: the median ratio of interleaved guarded/unguarded pairs per row.

    >>> _loop_lines({"steps": 9, "repeats": 5, "mc_dropout_t8": {"ratio": 0.8}})[1]
    '  mc_dropout_t8    ratio 0.8'
    """
    if "skipped" in loop or "error" in loop:
        return [f"loop: {_fmt(loop)}"]
    lines = [
        f"loop (guarded / unguarded steps per second, median of {loop.get('repeats')} "
        f"interleaved pairs of {loop.get('steps')} steps; {loop.get('ads', '')}):"
    ]
    keys = ("ratio", "unguarded_steps_per_s", "guarded_steps_per_s", "added_ms_per_step")
    for name, row in loop.items():
        if isinstance(row, dict):
            lines.append(f"  {name:<16} {_fmt(row, *keys)}")
    return lines


def render_bench(results: dict[str, Any]) -> str:
    """The results as a side-by-side text report.

    >>> r = {"meta": {"machine": "x", "cpus": 2, "python": "3", "wall_s": 1.0},
    ...      "enforcer": {"skipped": "s"}, "monitors": {"skipped": "s"}, "loop": {"skipped": "s"},
    ...      "rss": {"skipped": "s"}, "checks": {}}
    >>> render_bench(r).splitlines()[0]
    'deepguard bench on x, 2 CPUs, Python 3 (1.0 s)'
    """
    m = results["meta"]
    out = [
        f"deepguard bench on {m['machine']}, {m['cpus']} CPUs, Python {m['python']} "
        f"({m.get('wall_s')} s)"
    ]
    enf = results["enforcer"]
    if "enforcer" in enf:
        stats = ("median_us", "p99_us", "mean_us", "audited")
        out.append(
            f"per-step latency (µs; clock overhead {enf['clock_overhead_ns']:.0f} ns subtracted):"
        )
        out.append(f"  Enforcer.step, in-memory audit   {_fmt(enf['enforcer'], *stats)}")
        out.append(f"  Enforcer.step, durable JSONL     {_fmt(enf['enforcer_jsonl'], *stats)}")
        for key, what in (
            ("enforcer_c", "backend c, same trace    "),
            ("enforcer_nominal", "python, nominal trace    "),
            ("enforcer_c_nominal", "backend c, nominal trace "),
        ):
            if key in enf:
                out.append(f"  Enforcer.step, {what}  {_fmt(enf[key], *stats)}")
        out.append(f"  rtamt {enf['rtamt'].get('formula', '')}  {_fmt(enf['rtamt'], *stats)}")
        if "speedup_vs_rtamt" in enf:
            out.append(f"  speed-up vs rtamt: {enf['speedup_vs_rtamt']}x")
    else:
        out.append(f"enforcer: {_fmt(enf)}")
    mons = results["monitors"]
    out.append("Monitor.step (ms) and batched score_batch (frames/s):")
    if "skipped" in mons or "error" in mons:
        out.append(f"  {_fmt(mons)}")
    else:
        keys = ("p50_ms", "p99_ms", "batch_frames_per_s", "same_band_pct")
        for name, row in mons.items():
            out.append(f"  {name:<16} {_fmt(row, *keys)}")
    out.extend(_loop_lines(results["loop"]))
    rss = results["rss"]
    if "enforcer_only" in rss:
        out.append(
            "peak RSS: enforcer only " + _fmt(rss["enforcer_only"], "peak_rss_mb", "heavy_modules")
        )
        out.append("peak RSS: monitor + enforcer " + _fmt(rss["monitor_enforcer"], "peak_rss_mb"))
    else:
        out.append(f"peak RSS: {_fmt(rss)}")
    for key, check in results["checks"].items():
        verdict = {True: "met", False: "MISSED", None: "not measured"}[check["met"]]
        out.append(f"target {key}: {check['value']} (target {check['target']}) {verdict}")
    return "\n".join(out)
