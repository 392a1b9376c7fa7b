"""CSV tables: ``samples.csv`` (one row per Monte Carlo or sweep sample) and the flight's
``trajectory.csv`` and ``ground_track.csv``. Floats are written as ``repr(float)``, so they read
back exactly; the columns are listed in docs/outputs.md."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from rocketjax.analysis.dispersion import STATUS_NAMES
from rocketjax.core.params import LAUNCH_KEYS, SCALE_KEYS, VEHICLE_KEYS, FlightParams
from rocketjax.io.jsonfile import temporary_path

__all__ = [
    "CSV_INPUT_COLUMNS",
    "CSV_OUTPUT_COLUMNS",
    "CSV_COLUMNS",
    "csv_columns",
    "has_aero_table",
    "TRAJECTORY_COLUMNS",
    "GROUND_TRACK_COLUMNS",
    "body_columns",
    "SamplesCsv",
    "write_samples_csv",
    "read_samples_csv",
    "write_table",
]

CSV_INPUT_COLUMNS = LAUNCH_KEYS + VEHICLE_KEYS
CSV_OUTPUT_COLUMNS = ("landing_lat_deg", "landing_lon_deg", "range_km", "flight_time_s",
                      "apogee_km", "max_q_pa", "max_speed_mps")
CSV_COLUMNS = ("sample",) + CSV_INPUT_COLUMNS + ("status",) + CSV_OUTPUT_COLUMNS
TRAJECTORY_COLUMNS = (
    "t_s", "x_eci_m", "y_eci_m", "z_eci_m", "vx_eci_mps", "vy_eci_mps", "vz_eci_mps",
    "x_ecef_m", "y_ecef_m", "z_ecef_m",
    "lat_deg", "lon_deg", "alt_m", "q_pa", "powered", "layer",
    "track_az_deg", "track_el_deg", "track_slant_range_m",
    "vx_ecef_mps", "vy_ecef_mps", "vz_ecef_mps",  # added last: earlier columns keep their place
)
GROUND_TRACK_COLUMNS = ("t_s", "lat_deg", "lon_deg", "alt_m", "powered")


def csv_columns(names=(), aero_table: bool = False, stages: bool = False) -> tuple[str, ...]:
    """The columns of ``samples.csv`` for a run whose batched keys are ``names``: ``CSV_COLUMNS``
    with a column for each dispersed scale factor (``params.SCALE_KEYS``: density_scale,
    cd_scale, wind_scale, wind_direction_deg, wind_member) and each batched vehicle input
    (``"stage.NAME.KEY"``, ``"payload.KEY"``, ``rail_length_m``, in ``names`` order) before
    ``status``; with ``aero_table`` (an ``[aerodynamics]`` cd(Mach) table replaces ``cd``, which
    is then neither flown nor dispersed) without the ``cd`` column; with ``[[stage]]``
    (``stages``) without any ``[vehicle]`` key."""
    extra = tuple(k for k in SCALE_KEYS if k in names)
    extra += tuple(k for k in names if "." in k or k == "rail_length_m")
    inputs = LAUNCH_KEYS if stages else tuple(
        k for k in CSV_INPUT_COLUMNS if not (aero_table and k == "cd" and k not in names))
    return ("sample",) + inputs + extra + ("status",) + CSV_OUTPUT_COLUMNS


def has_aero_table(base: FlightParams) -> bool:
    """Whether a flight's parameters carry an ``[aerodynamics]`` cd(Mach) table."""
    return bool(np.size(getattr(base, "aero_mach", ())))


def body_columns(fields) -> tuple[str, ...]:
    """The columns of ``samples.csv`` after ``CSV_OUTPUT_COLUMNS``: the run's outputs
    (``runner.output_fields``) beyond ``runner.OUTPUT_FIELDS``, in their order: with spent stages
    or canopies the payload's ``impact_speed_mps``, then each spent stage's ``<body>_status``,
    ``<body>_landing_lat_deg``, ``<body>_landing_lon_deg``, ``<body>_range_km``,
    ``<body>_flight_time_s``, ``<body>_impact_speed_mps``; last, each body's landing error
    indicator (``landing_error_indicator_m``, then ``<body>_landing_error_indicator_m``)."""
    from rocketjax.analysis.runner import OUTPUT_FIELDS

    return tuple(k for k in fields if k not in OUTPUT_FIELDS)


class SamplesCsv:
    """Streaming writer of ``samples.csv`` (``csv_columns``), one ``runner.Chunk`` at a time.

    Written to a temporary file and moved into place by :meth:`close` (so an interrupted run never
    leaves a partial ``samples.csv``); :meth:`abort` removes the temporary file. Keys that are not
    batched take their value in ``base``; ``names`` are the batched keys (they add the columns of
    the dispersed scale factors); ``fields`` the run's outputs (``runner.output_fields``: each
    body's columns, :func:`body_columns`, after the others).
    """

    def __init__(self, path: Path | str, base: FlightParams, names=(), fields=()):
        self.path = Path(path)
        self.tmp = temporary_path(self.path)
        self._f = open(self.tmp, "w", newline="")
        columns = csv_columns(names, has_aero_table(base),
                              stages=np.size(base.stage_dry_mass_kg) > 0)
        self._inputs = columns[1:columns.index("status")]
        self._bodies = body_columns(fields)
        self._f.write(",".join(columns + self._bodies) + "\n")
        # the vehicle inputs have columns only when batched
        self._base = {k: repr(float(getattr(base, k))) for k in self._inputs
                      if k not in names or hasattr(base, k)}

    def write(self, chunk) -> None:
        c = chunk.count
        cols = [[str(i) for i in range(chunk.start, chunk.start + c)]]
        for k in self._inputs:
            if k in chunk.inputs:
                cols.append(list(map(repr, np.asarray(chunk.inputs[k], np.float64).tolist())))
            else:
                cols.append([self._base[k]] * c)
        cols.append([STATUS_NAMES.get(s, f"status_{s}") for s in chunk.outputs["status"].tolist()])
        for k in CSV_OUTPUT_COLUMNS:
            cols.append(list(map(repr, np.asarray(chunk.outputs[k], np.float64).tolist())))
        for k in self._bodies:
            if k.endswith("_status"):
                cols.append([STATUS_NAMES.get(s, f"status_{s}")
                             for s in np.asarray(chunk.outputs[k]).tolist()])
            else:
                cols.append(list(map(repr, np.asarray(chunk.outputs[k], np.float64).tolist())))
        self._f.write("".join(",".join(r) + "\n" for r in zip(*cols)))

    def close(self) -> None:
        self._f.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        self._f.close()
        try:
            self.tmp.unlink()
        except FileNotFoundError:
            pass


def write_samples_csv(path, samples) -> None:
    """Write ``samples.csv`` of a run's samples (``footprint.Samples``), chunk by chunk."""
    w = SamplesCsv(path, samples.base, samples.names, samples.fields)
    try:
        for ch in samples.chunks():
            w.write(ch)
    except BaseException:
        w.abort()
        raise
    w.close()


def read_samples_csv(path) -> list[dict]:
    """Rows of a ``samples.csv`` as dicts (floats exact; ``sample`` int; ``status`` and every
    ``<body>_status`` str)."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append({k: (int(v) if k == "sample" else v
                             if k == "status" or k.endswith("_status") else float(v))
                         for k, v in r.items()})
    return rows


def write_table(path, header, columns) -> None:
    """A CSV of equal-length ``columns`` under ``header``; floats as ``repr``."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([repr(float(x)) if isinstance(x, (float, np.floating)) else x for x in row])
