"""``fem.md``, ``fem.json`` and ``fem.png`` from the problems' JSON: nodes needed per error, convergence.

Per problem and mesher setting, the nodes needed for 1% and 0.5% error in the peak von Mises
stress (:func:`bench.fem.convergence.nodes_for`), the reference and its refinement sequence,
and each series as measured.  The issue's goal (adaptive anisomesh needs at most half the
nodes of the best Gmsh setting for 0.5%) is evaluated for every adaptive setting present.
"""
from __future__ import annotations

import json
import os
from typing import Dict, List, Optional

from .convergence import nodes_for
from .meshers import SETTINGS

TARGETS = (0.01, 0.005)


def _label(setting: str) -> str:
    return SETTINGS[setting].label if setting in SETTINGS else setting


def needed(series: List[Dict], target: float) -> Dict:
    """:func:`nodes_for` over the solved meshes of one series."""
    ok = [r for r in series if "error" in r]
    return nodes_for([r["nodes"] for r in ok], [r["error"] for r in ok], target)


def _cell(n: Dict) -> str:
    if n["nodes"] is None:
        return "-"
    k = f"{n['nodes'] / 1000:.1f}k" if n["nodes"] >= 1000 else str(n["nodes"])
    return {"=": k, "<=": f"≤ {k}", ">": f"> {k}"}[n["bound"]]


def summary_table(data: Dict) -> List[str]:
    """The headline table: nodes for 1% / 0.5% per problem and setting."""
    settings = list(dict.fromkeys(s for e in data["problems"].values() for s in e["series"]))
    out = ["| problem | reference (MPa) | " + " | ".join(_label(s) for s in settings) + " |",
           "|---|---|" + "---|" * len(settings)]
    for name, e in data["problems"].items():
        cells = []
        for s in settings:
            series = e["series"].get(s)
            cells.append(" / ".join(_cell(needed(series, t)) for t in TARGETS) if series else "not run")
        out.append(f"| {name} | {e['reference']['reference']:.2f} | " + " | ".join(cells) + " |")
    return out


def goal_lines(data: Dict) -> List[str]:
    """For each adaptive setting: its 0.5% nodes against half the best Gmsh setting's."""
    out = []
    for name, e in data["problems"].items():
        gmsh = [needed(v, TARGETS[1]) for k, v in e["series"].items() if k.startswith("gmsh")]
        gmsh = [g for g in gmsh if g["nodes"] is not None and g["bound"] != ">"]
        for k, v in e["series"].items():
            if not k.startswith("anisomesh_adapt"):
                continue
            mine = needed(v, TARGETS[1])
            if not gmsh or mine["nodes"] is None:
                out.append(f"- {name}, {_label(k)}: not decidable (a series did not reach 0.5%)")
                continue
            best = min(g["nodes"] for g in gmsh)
            met = mine["bound"] != ">" and mine["nodes"] <= 0.5 * best
            out.append(f"- {name}, {_label(k)}: {_cell(mine)} nodes for 0.5% against the best Gmsh "
                       f"setting's {best} → goal (≤ {best // 2}) {'met' if met else 'NOT met'}")
    return out


def reference_table(data: Dict) -> List[str]:
    out = ["| problem | levels: nodes → peak (MPa) | successive differences | observed order | "
           "extrapolated | reference | uncertainty |", "|---|---|---|---|---|---|---|"]
    for name, e in data["problems"].items():
        r = e["reference"]
        levels = ", ".join(f"{lv['nodes']} → {lv['peak']:.3f}" for lv in r["levels"])
        steps = ", ".join(f"{d:+.3f}" for d in r["steps"])
        order = f"{r['order']:.2f}" if r["order"] is not None else "-"
        ext = f"{r['extrapolated']:.3f}" if r["extrapolated"] is not None else "-"
        out.append(f"| {name} | {levels} | {steps} | {order} | {ext} | {r['reference']:.3f} | "
                   f"{100 * r['uncertainty']:.3f}% |")
    return out


def series_tables(data: Dict) -> List[str]:
    out = []
    for name, e in data["problems"].items():
        out += [f"**{name}**: {e['title']}", "", "| setting | sizes (mm) | nodes | peak (MPa) | error | "
                "mesh s | solve s |", "|---|---|---|---|---|---|---|"]
        for k, series in e["series"].items():
            for r in series:
                if "failed" in r:
                    sizes = SETTINGS[k].describe(tuple(r["size"])) if k in SETTINGS else r["size"]
                    out.append(f"| {_label(k)} | {sizes} | failed: {r['failed'].splitlines()[0][:160]} | | | | |")
                    continue
                out.append(f"| {_label(k)} | {r['describe']} | {r['nodes']} | {r['peak']:.3f} | "
                           f"{100 * r['error']:.3f}% | {r['mesh_seconds']:.1f} | {r['solve_seconds']:.0f} |")
        out.append("")
    return out


def markdown(data: Dict, command: str) -> str:
    m = data["meta"]
    head = [f"Run: `{command}` on {m.get('machine')}, FreeCAD {m.get('freecad')}, CalculiX {m.get('ccx')}, "
            f"Gmsh {m.get('gmsh')}; {m.get('when')}.", "",
            "Nodes needed for 1% / 0.5% error in the peak von Mises stress (tria6 shells, interpolated "
            "log-log in the error-vs-nodes series; `≤` every mesh of the series was below, `>` the finest "
            "was still above):", ""]
    body = summary_table(data) + [""]
    goals = goal_lines(data)
    body += (["Goal of issue 14 (0.5% error with at most half the nodes of the best Gmsh setting):", ""]
             + goals + [""]) if goals else ["No adaptive anisomesh series in this run.", ""]
    body += ["References (Gmsh with a mesh region on the feature, maximum and region sizes divided by √2 per level; "
             "Richardson extrapolation from the last three levels when they converge monotonically):", ""]
    body += reference_table(data) + ["", "Series as measured:", ""] + series_tables(data)
    return "\n".join(head + body)


def plot(data: Dict, path: str) -> Optional[str]:
    """Error vs nodes, one panel per problem (log-log); None when matplotlib is missing."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    probs = list(data["problems"].items())
    fig, axes = plt.subplots(1, len(probs), figsize=(5 * len(probs), 4), squeeze=False)
    for ax, (name, e) in zip(axes[0], probs):
        for k, series in e["series"].items():
            ok = [r for r in series if "error" in r]
            if ok:
                ax.loglog([r["nodes"] for r in ok], [max(100 * r["error"], 1e-3) for r in ok], "o-", label=_label(k))
        for t in TARGETS:
            ax.axhline(100 * t, color="grey", lw=0.5, ls="--")
        ax.set_title(name)
        ax.set_xlabel("nodes (tria6)")
        ax.set_ylabel("peak von Mises error (%)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(data: Dict, out: str, command: str) -> str:
    """Write ``out/fem.md``, ``out/fem.json`` (every problem's series in one file) and
    ``out/fem.png``; returns the markdown."""
    text = markdown(data, command)
    with open(os.path.join(out, "fem.json"), "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=1)
    with open(os.path.join(out, "fem.md"), "w", encoding="utf-8") as fh:
        fh.write(text + "\n")
    plot(data, os.path.join(out, "fem.png"))
    return text
