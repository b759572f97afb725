"""PNG figures beside the tables (matplotlib, Agg): Table II bars, Table IV, Fig. 2, the sweep."""

from __future__ import annotations

from pathlib import Path


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    from ovgrasp_studio.atomic import atomic_open

    with atomic_open(path, "wb", root=path.parent) as f:      # never through a planted link
        fig.savefig(f, format="png", dpi=110, bbox_inches="tight")
    _plt().close(fig)
    return path


def plot_table2(t2: dict, path: Path) -> Path:
    """Strict H-Mean with its 95 % interval per method, one panel per suite; chance as a line."""
    plt = _plt()
    suites = list(t2["suites"])
    fig, axes = plt.subplots(1, max(len(suites), 1), figsize=(6.5 * max(len(suites), 1), 3.8), squeeze=False)
    for ax, s in zip(axes[0], suites):
        rows = t2["suites"][s]["methods"]
        names = list(rows)
        for j, (key, label) in enumerate((("gsr", "GSR"), ("sar_strict", "SAR strict"), ("hmean_strict", "H strict"))):
            values = [100 * rows[m][key] for m in names]
            # the bounds are rounded for the record (4 places), so one may sit a rounding inside
            # the estimate (1/3 vs 0.3333): never a negative bar
            err = [[max(0.0, 100 * (rows[m][key] - rows[m]["ci"][key][0])) for m in names],
                   [max(0.0, 100 * (rows[m]["ci"][key][1] - rows[m][key])) for m in names]]
            ax.bar([i + (j - 1) * 0.27 for i in range(len(names))], values, 0.27, yerr=err, capsize=2, label=label)
        ch = t2["suites"][s]["chance"]["strict"]
        if ch is not None:
            ax.axhline(100 * ch, color="k", ls=":", lw=1, label="chance SAR strict")
        ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=7)
        ax.set_ylim(-2, 102)
        ax.set_ylabel("%")
        ax.set_title(f"{s}: {t2['suites'][s]['n_trials']} part asks, {t2['suites'][s]['instances']} instances")
        ax.legend(loc="upper right", fontsize=6)
    return _save(fig, path)


def plot_table4(t4: dict, path: Path) -> Path:
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    steps_all = sorted({c["steps"] for c in t4["cells"]})
    for color, sampler in zip(("C0", "C1"), sorted({c["sampler"] for c in t4["cells"]})):
        cells = [c for c in t4["cells"] if c["sampler"] == sampler]
        steps = [c["steps"] for c in cells]
        a.plot(steps, [100 * c["gsr"] for c in cells], "o-", color=color, label=f"{sampler} GSR")
        a.plot(steps, [100 * c["sar_strict"] for c in cells], "s--", color=color, label=f"{sampler} SAR strict")
        b.plot(steps, [c["denoise_ms"] or 0 for c in cells], "o-", color=color, label=sampler)
    for ax in (a, b):
        ax.set_xscale("log")
        ax.set_xticks(steps_all, [str(t) for t in steps_all])
        ax.minorticks_off()
        ax.set_xlabel("T (denoising steps)")
        ax.legend(fontsize=7)
    a.set_ylabel("%")
    a.set_ylim(-2, 102)
    b.set_ylabel("denoising ms")
    fig.suptitle("Table IV: steps and sampler")
    return _save(fig, path)


def plot_robustness(rob: dict, path: Path) -> Path:
    plt = _plt()
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(13, 3.4), constrained_layout=True)
    for ax, key, rows, label in ((a, "visible_ratio", rob["visible_surface"], "visible surface ratio"),
                                 (b, "n_points", rob["point_density"], "points in the cloud"),
                                 (c, "depth_noise_scale", rob.get("depth_noise", []), "depth noise (x the sensor model)")):
        if rows:
            x = [r[key] for r in rows]
            ax.plot(x, [100 * r["gsr"] for r in rows], "o-", label="GSR")
            ax.plot(x, [100 * r["sar_strict"] for r in rows], "s--", label="SAR strict")
            ax.plot(x, [100 * r["hmean_strict"] for r in rows], "^:", label="H-Mean strict")
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "not run", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel(label)
        ax.set_ylim(-2, 102)
    a.invert_xaxis()
    if rob["point_density"]:
        b.set_xscale("log", base=2)
        ticks = sorted(r["n_points"] for r in rob["point_density"])
        b.set_xticks(ticks, [str(t) for t in ticks])
        b.minorticks_off()
    b.invert_xaxis()
    a.set_ylabel("%")
    fig.suptitle("Fig. 2: robustness under occlusion, sparsity and depth noise")
    return _save(fig, path)


def plot_sweep(sweep: dict, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 4))
    pts = sweep["points"]
    sc = ax.scatter([100 * p["gsr"] for p in pts], [100 * p["sar"] for p in pts], c=[p["w_sem"] for p in pts],
                    s=14, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="w_sem")
    front = sorted(sweep["pareto"], key=lambda p: p["gsr"])
    ax.plot([100 * p["gsr"] for p in front], [100 * p["sar"] for p in front], "r-", lw=1.2, label="Pareto front")
    d = sweep["default"]
    ax.plot([100 * d["gsr"]], [100 * d["sar"]], "k*", ms=12, label="run's parameters")
    ax.set_xlabel("GSR %")
    ax.set_ylabel("SAR % (strict, the asked part)")
    ax.set_title(f"GSR-SAR over w_sem x tau_s ({sweep['n']} trials)")
    ax.legend(fontsize=7)
    return _save(fig, path)
