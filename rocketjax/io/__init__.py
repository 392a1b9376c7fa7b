"""File formats and figures of rocketjax results: JSON, CSV, KML, GeoJSON and PNG.

The writers take the library's result objects (``rocketjax.nominal``, ``rocketjax.monte_carlo``,
``rocketjax.grid_sweep``): ``products`` writes each command's set of files, ``geo`` the maps (KML
and GeoJSON, cut at the antimeridian), ``tables`` the CSV files, ``jsonfile`` strict JSON, and
``plots`` and ``maps`` the figures (imported only when a figure is drawn: they load matplotlib).
"""

from rocketjax.io.geo import Document, Feature, Folder, Style, write_geojson, write_kml
from rocketjax.io.jsonfile import dumps, write_json
from rocketjax.io.products import write_footprint_files, write_nominal_files, write_sweep_files
from rocketjax.io.tables import SamplesCsv, read_samples_csv, write_samples_csv

__all__ = [
    "Document",
    "Feature",
    "Folder",
    "Style",
    "SamplesCsv",
    "dumps",
    "read_samples_csv",
    "write_footprint_files",
    "write_geojson",
    "write_json",
    "write_kml",
    "write_nominal_files",
    "write_samples_csv",
    "write_sweep_files",
]
