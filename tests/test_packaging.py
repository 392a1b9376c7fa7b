"""What a user needs to build on the package: a licence, the package metadata, one version."""

import importlib.metadata
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import rocketjax

REPO = Path(__file__).resolve().parents[1]


def test_apache_license_file():
    text = (REPO / "LICENSE").read_text()
    assert text.lstrip().startswith("Apache License")
    assert "Version 2.0, January 2004" in text
    assert "TERMS AND CONDITIONS FOR USE, REPRODUCTION, AND DISTRIBUTION" in text
    assert "END OF TERMS AND CONDITIONS" in text


def test_pyproject_metadata():
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert meta["license"] == "Apache-2.0"
    assert meta["license-files"] == ["LICENSE"]
    assert len(meta["keywords"]) >= 3
    assert any(c.startswith("Topic :: Scientific/Engineering") for c in meta["classifiers"])
    assert "Programming Language :: Python :: 3.11" in meta["classifiers"]
    # the version is read from one place, never written in pyproject.toml
    assert "version" not in meta and meta["dynamic"] == ["version"]


def test_one_version_everywhere():
    version = rocketjax.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", version)
    assert importlib.metadata.version("rocketjax") == version
    assert importlib.metadata.metadata("rocketjax")["License-Expression"] == "Apache-2.0"
    # the project's own files: what git tracks (a build leaves build/lib copies behind)
    ls = subprocess.run(["git", "-C", str(REPO), "ls-files"], capture_output=True, text=True)
    if ls.returncode == 0:
        files = [REPO / f for f in ls.stdout.split()]
    else:  # not a git checkout: every file but the build products and environments
        skip = {".venv", "build", "dist"}
        files = [p for p in REPO.glob("**/*") if not skip & set(p.parts)
                 and not any(x.endswith(".egg-info") for x in p.parts)]
    written = [p.relative_to(REPO).as_posix() for p in files
               if p.suffix in (".py", ".toml", ".cfg") and p.is_file()
               and f'"{version}"' in p.read_text(errors="replace")]
    assert written == ["rocketjax/_version.py"]


def test_version_option():
    r = subprocess.run([sys.executable, "-m", "rocketjax", "--version"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == f"rocketjax {rocketjax.__version__}"
