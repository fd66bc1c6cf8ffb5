"""Reports of the design studies: sweep.csv / sweep.json and their plots, a search's plot, and
compare.md / compare.json with two bar charts (matplotlib, Agg backend; written by
``rocker_bogie study ... --out DIR``)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from .runner import STUDY_TERRAINS, half_figure

__all__ = ["write_sweep", "plot_search", "write_compare"]


def _write_sweep_csv(path: Path, rows: list[dict], names: list[str]) -> None:
    """sweep.csv: the swept parameters ``names`` and the max size (m) of each row, then one
    line per trial tried (sizes m, times s, work and energy J, power W, angles rad)."""
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            names
            + [
                "max_m",
                "size_m",
                "outcome",
                "passed",
                "sim_time_s",
                "work_J",
                "energy_J",
                "efficiency",
                "average_power_W",
                "max_roll_rad",
                "max_pitch_rad",
            ]
        )
        for r in rows:
            for t in r["trials"]:
                w.writerow(
                    [r[n] for n in names]
                    + [
                        r["max_m"],
                        t["size"],
                        t["outcome"],
                        t["passed"],
                        t["sim_time_s"],
                        t["work_J"],
                        t["energy_J"],
                        t["efficiency"],
                        t["average_power_W"],
                        t["max_roll_rad"],
                        t["max_pitch_rad"],
                    ]
                )


def _draw_max_against(ax, rows: list[dict], names: list[str], n: str, study: str) -> None:
    """Max size (m) against swept parameter ``n``, one line per setting of the other parameters."""
    others = [m for m in names if m != n]
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault(tuple(r[m] for m in others), []).append(r)
    for key, rs in groups.items():
        rs = sorted(rs, key=lambda r: r[n])
        ax.plot(
            [r[n] for r in rs],
            [r["max_m"] if r["max_m"] is not None else math.nan for r in rs],
            "o-",
            label=", ".join(f"{m}={v}" for m, v in zip(others, key)) or None,
        )
    ax.set_xlabel(n)
    ax.set_ylabel(f"max {STUDY_TERRAINS[study][1]} (m)")
    ax.set_title(f"{study}: max {STUDY_TERRAINS[study][1]} against {n}")
    if others:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def _draw_efficiency(ax, rows: list[dict], names: list[str], study: str) -> None:
    """Efficiency against feature size (m) of the trials that got over, one line per row."""
    for r in rows:
        pts = [
            (t["size"], t["efficiency"]) for t in r["trials"] if t["passed"] and t["efficiency"] is not None
        ]
        if pts:
            ax.plot(*zip(*sorted(pts)), "o-", label=", ".join(f"{m}={r[m]}" for m in names))
    ax.set_xlabel(f"{STUDY_TERRAINS[study][1]} (m)")
    ax.set_ylabel("efficiency (m g h / energy)")
    ax.set_title("efficiency against feature size (runs that got over)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def write_sweep(rows: list[dict], out: Path, study: str) -> dict[str, str]:
    """sweep.csv (one row per grid point and size tried), sweep.json, and the plots: max size
    against each swept parameter, efficiency against feature size."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    names = [k for k in rows[0] if k not in ("max_m", "monotone", "trials")]
    files = {}
    _write_sweep_csv(out / "sweep.csv", rows, names)
    files["csv"] = str(out / "sweep.csv")
    (out / "sweep.json").write_text(json.dumps(rows, indent=2))
    files["json"] = str(out / "sweep.json")
    for n in names:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        _draw_max_against(ax, rows, names, n, study)
        fig.tight_layout()
        fig.savefig(out / f"max_vs_{n}.png", dpi=110)
        plt.close(fig)
        files[f"max_vs_{n}"] = str(out / f"max_vs_{n}.png")
    fig, ax = plt.subplots(figsize=(5, 3.5))
    _draw_efficiency(ax, rows, names, study)
    fig.tight_layout()
    fig.savefig(out / "efficiency_vs_size.png", dpi=110)
    plt.close(fig)
    files["efficiency_vs_size"] = str(out / "efficiency_vs_size.png")
    return files


def plot_search(result: dict, path: Path, dpi: int = 110) -> Path:
    """Outcome and efficiency at every size tried by one search (PNG at ``dpi``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result["trials"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ok = [t for t in tr if t["passed"]]
    bad = [t for t in tr if not t["passed"]]
    ax.plot(
        [t["size"] for t in ok],
        [t["efficiency"] if t["efficiency"] is not None else 0 for t in ok],
        "go",
        label="got over: efficiency",
    )
    ax.plot(
        [t["size"] for t in bad],
        [0.0] * len(bad),
        "rx",
        label="failed (" + ", ".join(sorted({t["outcome"] for t in bad})) + ")",
    )
    m = result.get(f"max_{result['measure']}_m")
    if m is not None:
        ax.axvline(m, color="k", ls="--", lw=1, label=f"max {m:.2f} m")
    ax.set_xlabel(f"{result['measure']} (m)")
    ax.set_ylabel("efficiency")
    ax.set_title(
        f"{result['study']}: {result['vehicle']} on {result['terrain']} ({result['soil'] or 'its soil'})"
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _fmt(v, d: int = 2) -> str:
    """A table cell: ``-`` for None, a float to ``d`` decimals, anything else as its text."""
    return "-" if v is None else (f"{v:.{d}f}" if isinstance(v, float) else str(v))


def _half_cell(r: dict, name: str) -> str:
    """Design ``name``'s figure at half the smaller maximum in compare row ``r`` (efficiency, or
    average power W; the size in m), ``-`` when it was not run."""
    h = r.get(f"at_half_{name}")
    if not h:
        return "-"
    key = half_figure(r["terrain"])
    unit = "" if key == "efficiency" else " W"
    soil = h.get("efficiency_with_soil_work")
    both = (
        f" (with soil work {_fmt(soil, 3)})"
        if key == "efficiency" and soil is not None and (h[key] is None or abs(soil - h[key]) > 5e-4)
        else ""
    )
    return f"{_fmt(h[key], 3)}{both}{unit} at {h['size']:.3f} m" + ("" if h["passed"] else " (failed)")


def _compare_lines(result: dict) -> list[str]:
    """The lines of compare.md: the title, the rules, the plots, the table, what the figures are."""
    a, b = result["vehicles"]
    law = result.get("traction_law", "optimal")
    touch = "tolerated" if result.get("allow_interference") else "a failure"
    lines = [
        f"# {a} against {b}",
        "",
        f"Traction split: {law}; the body or a link touching the terrain: {touch}.",
        "",
        "![maximum sizes](compare_max.png) ![at half the smaller maximum](compare_half.png)",
        "",
        f"| terrain | soil | measure | {a} max (m) | {b} max (m) | change (%) "
        f"| at half the smaller max: {a} | {b} |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['terrain']} | {r['soil']} | {r['measure']} | {_fmt(r['max_' + a])} | "
            f"{_fmt(r['max_' + b])} | "
            f"{_fmt(r['change_percent'], 1)} | {_half_cell(r, a)} | {_half_cell(r, b)} |"
        )
    lines += [
        "",
        "At half the smaller max, the figures are over the feature window (from wheel one on the "
        "feature's first node to every wheel past its last), as the thesis measures: "
        "efficiency = m_t g (height gained) / energy, the thesis's (Sec. 5.2; terrains I, II), with "
        "the figure that also counts the sand's rolling-resistance work in brackets where it differs; "
        "average power = energy / time "
        "(III and IV, which the rover comes back down, and the crevasses V and VI).",
        "Generated by `rocker_bogie study compare`.",
    ]
    return lines


def _half_value(r: dict, name: str):
    """Design ``name``'s figure at half the smaller maximum in compare row ``r``, or None."""
    h = r.get(f"at_half_{name}") or {}
    return h.get(half_figure(r["terrain"]))


def _draw_bars(ax, rows: list[dict], vehicles, value, ylabel: str) -> None:
    """The two designs' ``value(row, name)`` side by side, one group per terrain and soil."""
    a, b = vehicles
    labels = [f"{r['terrain'].replace('terrain_', '')}\n{r['soil']}" for r in rows]
    x = list(range(len(rows)))
    for name, off in ((a, -0.2), (b, 0.2)):
        ax.bar([i + off for i in x], [value(r, name) or 0 for r in rows], width=0.4, label=name)
    ax.set_xticks(x, labels)
    ax.set_ylabel(ylabel)
    ax.legend()


def write_compare(result: dict, out: Path, dpi: int = 110) -> dict[str, str]:
    """compare.md (the table, with the plots beside it), compare.json and two PNGs (at ``dpi``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.md").write_text("\n".join(_compare_lines(result)) + "\n")
    (out / "compare.json").write_text(json.dumps(result, indent=2))
    for path, value, ylabel in (
        (out / "compare_max.png", lambda r, name: r[f"max_{name}"], "max height / depth (m)"),
        (out / "compare_half.png", _half_value, "efficiency (I, II) / average power W (III-VI)"),
    ):
        fig, ax = plt.subplots(figsize=(8, 3.5))
        _draw_bars(ax, result["rows"], result["vehicles"], value, ylabel)
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
    return {
        "markdown": str(out / "compare.md"),
        "json": str(out / "compare.json"),
        "max_plot": str(out / "compare_max.png"),
        "half_plot": str(out / "compare_half.png"),
    }
