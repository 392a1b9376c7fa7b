"""Generate rocketjax/data/ussa1976_86_1000km.csv: the U.S. Standard Atmosphere 1976 above 86 km.

    python3 studies/make_ussa1976_table.py [--out rocketjax/data/ussa1976_86_1000km.csv]

Needs the ``ussa1976`` package (0.3.x; ``pip install ussa1976``), which is not a dependency of
rocketjax: the table it writes is committed, and rocketjax reads only the table.

Rows: every whole kilometre of geometric altitude from 86 to 1000 km (915 rows), the density
[kg/m^3] and the kinetic temperature [K] of the standard's upper region (86-1000 km: the
diffusion model of its number densities and its temperature profile). Every row, 86 km included,
comes from the package's upper-region branch (``ussa1976.core.compute_high_altitude``):
``ussa1976.compute`` itself evaluates exactly 86 km with the lower-region formulas (molecular-scale
temperature, 186.946 K), whereas the upper region starts from the kinetic temperature 186.8673 K
and its own number densities. The small step between the two at 86 km is the standard's join,
which rocketjax keeps as a located breakpoint. Values are written as Python's shortest
round-trip representation, so that they read back bit for bit.
"""

import argparse
from pathlib import Path

import numpy as np

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "rocketjax" / "data" / "ussa1976_86_1000km.csv"


def compute_table():
    """(altitude_m (915,), density_kgpm3 (915,), temperature_k (915,), package version)."""
    import ussa1976
    from ussa1976 import core

    version = ussa1976.__version__
    if not version.startswith("0.3."):
        raise SystemExit(f"ussa1976 {version} found; this table is defined with version 0.3.x")
    alt_m = np.arange(86, 1001, dtype=np.float64) * 1000.0
    ds = core.init_data_set(z=alt_m)
    core.compute_high_altitude(data_set=ds, inplace=True)
    rho = np.asarray(ds["rho"].values, dtype=np.float64)
    temp = np.asarray(ds["t"].values, dtype=np.float64)
    if not (np.all(np.isfinite(rho)) and np.all(rho > 0) and np.all(np.isfinite(temp))
            and np.all(temp > 0)):
        raise SystemExit("the package returned non-finite or non-positive values")
    return alt_m, rho, temp, version


def write_table(path, alt_m, rho, temp, version):
    lines = [
        "# U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), upper region: density and kinetic",
        "# temperature at every whole kilometre of geometric altitude from 86 to 1000 km.",
        f"# Computed with the ussa1976 package, version {version} (its upper-region branch,",
        "# ussa1976.core.compute_high_altitude, at every row, 86 km included).",
        "# Made by: python3 studies/make_ussa1976_table.py",
        "altitude_m,density_kgpm3,temperature_k",
    ]
    for z, r, t in zip(alt_m, rho, temp):
        lines.append(f"{int(z)},{float(r)!r},{float(t)!r}")
    Path(path).write_text("\n".join(lines) + "\n", encoding="ascii")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(DEFAULT_OUT))
    args = ap.parse_args(argv)
    alt_m, rho, temp, version = compute_table()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_table(args.out, alt_m, rho, temp, version)
    print(f"wrote {args.out}: {len(alt_m)} rows, ussa1976 {version}; "
          f"rho(86 km) = {rho[0]:.6e}, rho(1000 km) = {rho[-1]:.6e} kg/m^3")


if __name__ == "__main__":
    main()
