"""A user's install: the wheel built from this tree, installed (not editable) into a
fresh virtual environment, renders the showcase from another folder. Nothing is
downloaded: the wheel is built without build isolation and installed without its
dependencies, which the new environment takes from the one running the tests."""
import os
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from PIL import Image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOURCES = ("pyproject.toml", "README.md", "raycaster", "app", "assets")


def run(cmd, cwd, env=None, timeout=300) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{cmd}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r


def source_modules(src: str) -> set[str]:
    """The .py files of the two packages, as paths inside the wheel."""
    out = set()
    for pkg in ("raycaster", "app"):
        for folder, dirs, files in os.walk(os.path.join(src, pkg)):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            out.update(os.path.relpath(os.path.join(folder, f), src).replace(os.sep, "/")
                       for f in files if f.endswith(".py"))
    return out


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv folder, wheel path): the project's wheel installed into a new venv."""
    try:
        from setuptools.command.bdist_wheel import bdist_wheel  # noqa: F401
    except ImportError:
        pytest.fail("building a wheel without build isolation needs setuptools >= 70.1: pip install -e '.[test]'")
    tmp = tmp_path_factory.mktemp("install")
    # Build from a copy, so that the build's own folders never land in the work tree.
    src = tmp / "src"
    for name in SOURCES:
        path = os.path.join(ROOT, name)
        if os.path.isdir(path):
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            os.makedirs(src, exist_ok=True)
            shutil.copy(path, src / name)
    dist = tmp / "dist"
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q",
         "-w", str(dist), str(src)], cwd=tmp)
    (wheel,) = dist.glob("raycaster-*.whl")
    venv = tmp / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=tmp)
    python = str(venv / "bin" / "python")
    purelib = run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp).stdout.strip()
    # The dependencies come from the environment running the tests (a .pth line adds
    # its site-packages after the new venv's own, where the wheel goes). That folder's
    # own .pth files, the editable install among them, are not run from there.
    deps = {os.path.dirname(os.path.dirname(m.__file__)) for m in (np, Image)}
    with open(os.path.join(purelib, "project_deps.pth"), "w") as fh:
        fh.write("".join(d + "\n" for d in sorted(deps)))
    run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index", "-q", str(wheel)],
        cwd=tmp)
    return venv, wheel, src


def user_env(tmp) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env["NUMBA_CACHE_DIR"] = str(tmp / "numba-cache")  # compiled kernels cached beside the test, not in the venv
    return env


def test_the_wheel_holds_every_module_and_the_assets(installed):
    _, wheel, src = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = source_modules(str(src)) - names
    assert not missing, f"modules not in the wheel (pyproject.toml's packages): {sorted(missing)}"
    assets = ["showcase.scn", "torusknot.ply", "textured-cube.glb", "textured-can.obj",
              "textured-can.mtl", "textured-can.png", "vertex-colours.ply", "checker.png"]
    assert {f"raycaster/assets/{a}" for a in assets} <= names


def test_an_installed_raycast_renders_its_showcase_from_any_folder(installed, tmp_path):
    venv, _, _ = installed
    env = user_env(tmp_path)
    where = tmp_path / "elsewhere"
    where.mkdir()
    probe = ("import raycaster, raycaster.userio as u; print(raycaster.__file__); print(u.default_scene_path()); "
             "print(u.asset_path('torusknot.ply'))")
    lines = run([str(venv / "bin" / "python"), "-c", probe], cwd=where, env=env).stdout.split()
    assert all(os.path.realpath(p).startswith(os.path.realpath(str(venv))) for p in lines), lines
    run([str(venv / "bin" / "raycast"), "render", "-o", "x.png", "--width", "64", "--height", "48"], cwd=where,
        env=env)
    assert Image.open(where / "x.png").size == (64, 48)
    info = run([str(venv / "bin" / "raycast"), "info"], cwd=where, env=env).stdout
    assert "showcase.scn" in info and "primitives:" in info
