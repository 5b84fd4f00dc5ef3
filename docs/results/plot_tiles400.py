"""Plot RMS against bytes on the six shared 400x400 tiles: odetlap's runs beside the peer
codecs. Not part of the build; needs matplotlib.

    python docs/results/plot_tiles400.py docs/results/tiles400-default.csv \
        ../shared/results/peers-tiles400.csv docs/results/tiles400-rms-vs-bytes.png
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.ticker

ours_csv, peers_csv, out_png = sys.argv[1:4]
tiles = ["hill1", "hill2", "hill3", "mtn1", "mtn2", "mtn3"]
ours = {}
for r in csv.DictReader(open(ours_csv)):
    name = os.path.splitext(os.path.basename(r["input"]))[0]
    ours.setdefault(name, []).append((int(r["bytes"]), float(r["rms"]), float(r["max_abs"])))
peers = {}
for r in csv.DictReader(open(peers_csv)):
    if r["mode"] != "bytes" or r["status"] != "ok":
        continue
    key = (r["dem"].replace(".tif", ""), r["codec"])
    peers.setdefault(key, []).append((int(r["bytes"]), float(r["rms"]), float(r["max_abs"])))

fig, axes = plt.subplots(2, 6, figsize=(22, 7.5), sharex=True)
styles = {"jpeg2k": "o-", "htj2k": "v-", "sperr-bpp": "s-", "sz3": "^-", "lerc+zstd": "x-"}
for col, t in enumerate(tiles):
    for row, (metric, label) in enumerate([(1, "RMS error (m)"), (2, "max abs error (m)")]):
        ax = axes[row][col]
        for codec, style in styles.items():
            pts = sorted(peers.get((t, codec), []))
            if pts:
                ax.plot([p[0] for p in pts], [p[metric] for p in pts], style, ms=4, lw=1, label=codec)
        pts = sorted(ours.get(t, []))
        if pts:
            ax.plot([p[0] for p in pts], [p[metric] for p in pts], "*", color="crimson", ms=13,
                    label="odetlap (paper's method, 1000 points)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks([1500, 3000, 5000, 10000, 20000])
        ax.set_xticklabels(["1.5k", "3k", "5k", "10k", "20k"])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        ax.grid(True, which="both", alpha=0.3)
        if row == 0:
            ax.set_title(t)
        else:
            ax.set_xlabel("file size (bytes)")
        if col == 0:
            ax.set_ylabel(label)
handles, labels = axes[0][0].get_legend_handles_labels()
fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=10)
fig.suptitle("Six 400x400 DEM tiles: error against file size (lower is better)")
fig.tight_layout(rect=(0, 0.05, 1, 1))
fig.savefig(out_png, dpi=90)
print("wrote", out_png)
