#!/usr/bin/env python3
"""Renders an .odtl file and a GeoTIFF as QGIS raster layers, headless, the same way
(one grey band stretched over the GeoTIFF's range, 600 x 600 pixels), and compares the
two images. Prints one JSON line: whether QGIS opened each, the driver it opened the
.odtl file with, and the per-pixel differences.

    QT_QPA_PLATFORM=offscreen GDAL_DRIVER_PATH=target/gdal-plugins \\
        /usr/bin/python3 gdal/qgis_render.py x.odtl x.tif out_dir [whole|zoom]

`whole` (the default) draws the GeoTIFF's extent: a grid larger than the image is drawn
from the .odtl file's overviews (the GeoTIFF has none); `zoom` draws the middle quarter
of it, a pixel or more a cell, from the full grid.

Needs python3-qgis (Debian); the CLI tests run it (crates/odetlap-cli/tests/cli/gdal.rs).
"""

import json
import os
import sys

from qgis.core import (
    QgsApplication,
    QgsContrastEnhancement,
    QgsMapRendererParallelJob,
    QgsMapSettings,
    QgsRasterLayer,
    QgsSingleBandGrayRenderer,
)
from qgis.PyQt.QtCore import QSize
from qgis.PyQt.QtGui import QColor


def render(layer, extent, lo, hi, path):
    renderer = QgsSingleBandGrayRenderer(layer.dataProvider(), 1)
    stretch = QgsContrastEnhancement(layer.dataProvider().dataType(1))
    stretch.setContrastEnhancementAlgorithm(QgsContrastEnhancement.StretchToMinimumMaximum)
    stretch.setMinimumValue(lo)
    stretch.setMaximumValue(hi)
    renderer.setContrastEnhancement(stretch)
    layer.setRenderer(renderer)
    settings = QgsMapSettings()
    settings.setLayers([layer])
    settings.setDestinationCrs(layer.crs())
    settings.setExtent(extent)
    settings.setOutputSize(QSize(600, 600))
    settings.setBackgroundColor(QColor(255, 0, 255))
    job = QgsMapRendererParallelJob(settings)
    job.start()
    job.waitForFinished()
    image = job.renderedImage()
    image.save(path)
    return image


def main():
    odtl, tif, out = sys.argv[1:4]
    zoom = len(sys.argv) > 4 and sys.argv[4] == "zoom"
    app = QgsApplication([], False)
    app.initQgis()
    a = QgsRasterLayer(odtl, "odtl", "gdal")
    b = QgsRasterLayer(tif, "tif", "gdal")
    result = {"odtl_valid": a.isValid(), "tif_valid": b.isValid()}
    if a.isValid() and b.isValid():
        from osgeo import gdal  # the GDAL QGIS reads through

        result["odtl_driver"] = gdal.Open(odtl).GetDriver().ShortName
        stats = b.dataProvider().bandStatistics(1)
        lo, hi = stats.minimumValue, stats.maximumValue
        extent = b.extent()
        if zoom:
            extent = extent.buffered(0)
            extent.scale(0.5)
        ia = render(a, extent, lo, hi, os.path.join(out, "odtl.png"))
        ib = render(b, extent, lo, hi, os.path.join(out, "tif.png"))
        worst, total, differ, painted = 0, 0, 0, 0
        for y in range(ia.height()):
            for x in range(ia.width()):
                pa, pb = ia.pixel(x, y), ib.pixel(x, y)
                d = max(abs(((pa >> s) & 255) - ((pb >> s) & 255)) for s in (0, 8, 16))
                worst = max(worst, d)
                total += d
                differ += d > 0
                painted += (pb & 0xFFFFFF) != 0xFF00FF
        n = ia.width() * ia.height()
        result.update(
            width=ia.width(), height=ia.height(), max_diff=worst, mean_diff=total / n,
            pixels_differing=differ, pixels_painted=painted,
        )
    print(json.dumps(result), flush=True)
    # Layers go before QGIS does (QGIS 3.22 crashes on exit otherwise, GeoTIFF layers too).
    del a, b
    app.exitQgis()


if __name__ == "__main__":
    main()
