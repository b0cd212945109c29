#!/usr/bin/python3
"""Figures of the evaluation benchmarks (bench_table1, bench_pareto, bench_stability), drawn with
Debian's python3-matplotlib from the files the benchmarks write:

  plots.py table1 FIGURES.json          one row of images per capture, labelled by method
  plots.py pareto POINTS.csv OUT.png    held-out PSNR against fit time, Pareto front, paper's point
  plots.py stability RUNS.csv OUTDIR    one figure per sweep: PSNR mean and spread over seeds
"""
import csv
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402


def table1(figures_json):
    for fig in json.load(open(figures_json)):
        images = fig["images"]
        if not images:
            continue
        f, axes = plt.subplots(1, len(images), figsize=(2.2 * len(images), 2.6))
        axes = axes if len(images) > 1 else [axes]
        for ax, im in zip(axes, images):
            ax.imshow(mpimg.imread(im["path"]))
            ax.set_title(im["label"].replace("ours ", "ours\n").replace(" + ", "\n+ "), fontsize=8)
            ax.axis("off")
        f.suptitle(f"{fig['capture']}: {fig.get('frame', '')} (novel view, novel light)", fontsize=9)
        f.tight_layout()
        f.savefig(fig["output"], dpi=150)
        plt.close(f)


def pareto(points_csv, out_png, paper_psnr=29.71, paper_seconds=32 * 3600):
    rows = [r for r in csv.DictReader(open(points_csv)) if r["ok"] == "1"]
    t = [float(r["fit_seconds"]) for r in rows]
    p = [float(r["psnr_db"]) for r in rows]
    # The Pareto front: no other point is both faster and better.
    front = sorted((ti, pi) for ti, pi in zip(t, p) if not any(tj <= ti and pj > pi or tj < ti and pj >= pi for tj, pj in zip(t, p)))
    f, (wide, near) = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1, 1.6]})
    knobs = sorted(set(r["knob"] for r in rows))
    for ax in (wide, near):
        for k in knobs:
            ax.scatter([float(r["fit_seconds"]) for r in rows if r["knob"] == k], [float(r["psnr_db"]) for r in rows if r["knob"] == k],
                       label=k, s=22)
        ax.step([x for x, _ in front], [y for _, y in front], where="post", color="k", lw=1, label="Pareto front")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylabel("held-out PSNR (dB, sRGB, hair mask)")
    for r in rows:
        near.annotate(f"{r['knob']}: {r['value']}", (float(r["fit_seconds"]), float(r["psnr_db"])), fontsize=6, xytext=(3, 2),
                      textcoords="offset points")
    wide.scatter([paper_seconds], [paper_psnr], marker="*", s=140, color="crimson", label="paper (real data, 32 GPU-hours)")
    wide.annotate(f"paper: {paper_psnr} dB in 32 GPU-hours\n(on its real captures: a reference point,\nnot the same data)",
                  (paper_seconds, paper_psnr), fontsize=7, xytext=(-175, -40), textcoords="offset points")
    wide.set_xscale("log")
    wide.set_xlabel("fit time (s, log scale)")
    wide.legend(fontsize=7, loc="lower right")
    near.set_xlabel("fit time, stage 1 + stage 2 (s, 2 CPU cores)")
    near.set_title("our points (small); one knob changed from the default each", fontsize=9)
    f.tight_layout()
    f.savefig(out_png, dpi=150)


def stability(runs_csv, out_dir):
    rows = list(csv.DictReader(open(runs_csv)))
    for sweep in sorted(set(r["sweep"] for r in rows)):
        rs = [r for r in rows if r["sweep"] == sweep]
        levels = []
        for r in rs:
            if r["level"] not in levels:
                levels.append(r["level"])
        f, ax = plt.subplots(figsize=(4.5, 3.2))
        for i, lv in enumerate(levels):
            vals = [float(r["psnr_db"]) for r in rs if r["level"] == lv and r["ok"] == "1"]
            ax.scatter([i] * len(vals), vals, s=12, color="tab:blue", alpha=0.6)
            if vals:
                m = sum(vals) / len(vals)
                ax.errorbar([i], [m], yerr=[(sum((v - m) ** 2 for v in vals) / max(1, len(vals) - 1)) ** 0.5], fmt="o",
                            color="k", capsize=4)
            failed = sum(1 for r in rs if r["level"] == lv and r["ok"] != "1")
            if failed:
                ax.annotate(f"{failed} failed", (i, ax.get_ylim()[0]), fontsize=7, color="crimson")
        ax.set_xticks(range(len(levels)))
        ax.set_xticklabels(levels, fontsize=7)
        ax.set_title(sweep, fontsize=9)
        ax.set_ylabel("held-out PSNR (dB)")
        ax.grid(True, alpha=0.3)
        f.tight_layout()
        f.savefig(f"{out_dir}/stability_{sweep}.png", dpi=150)
        plt.close(f)


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] not in ("table1", "pareto", "stability"):
        sys.exit(__doc__)
    {"table1": table1, "pareto": pareto, "stability": stability}[sys.argv[1]](*sys.argv[2:])
