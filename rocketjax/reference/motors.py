"""The reference path's own reading of motor files (RASP ``.eng``, RockSim ``.rse``).

Written apart from the scenario parser (``rocketjax.scenario.motors``) so the two check each
other: a plain token scan of the ``.eng`` text, and ``xml.etree`` for ``.rse``. It assumes a file
the scenario parser has accepted; it raises ``ValueError`` on what it cannot read.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path


def read_curve(path) -> tuple[list[float], list[float], float, float]:
    """(times [s], thrusts [N], propellant mass [kg], loaded mass [kg]) of the first motor in a
    file, the implied (0, 0) point added where the first point is later than 0."""
    p = Path(path)
    text = p.read_bytes().decode("utf-8-sig", errors="replace")
    if p.suffix.lower() == ".rse":
        root = ET.fromstring(text)
        eng = next(e for e in root.iter() if e.tag.lower() == "engine")
        attrs = {k.lower(): v for k, v in eng.attrib.items()}
        pts = [{k.lower(): v for k, v in d.attrib.items()} for d in eng.iter()
               if d.tag.lower() == "eng-data"]
        times = [float(d["t"]) for d in pts]
        thrusts = [float(d["f"]) for d in pts]
        prop, total = float(attrs["propwt"]) / 1000.0, float(attrs["initwt"]) / 1000.0
    else:
        rows = []
        for raw in text.splitlines():
            body = raw.partition(";")[0].split()
            if body:
                rows.append(body)
        if not rows:
            raise ValueError(f"{p}: no motor")
        head = rows[0]
        prop, total = float(head[4]), float(head[5])
        times, thrusts = [], []
        for row in rows[1:]:
            if not row[0].replace(".", "", 1).replace("e", "", 1).replace("-", "").isdigit():
                break  # the next motor's header
            times.append(float(row[0]))
            thrusts.append(float(row[1]))
    if times[0] > 0.0:
        times, thrusts = [0.0] + times, [0.0] + thrusts
    return times, thrusts, prop, total
