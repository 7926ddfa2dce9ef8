"""raycaster: the headless ray-casting core (numpy, numba and Embree). Never imports GL.

The names below load their modules on first use, so that ``import raycaster`` itself is
instant (an entry point installs its Ctrl-C handler before numpy is imported) and a
program pays only for what it uses.
"""
from __future__ import annotations

import sys
import types
from importlib import import_module

#: each public name and the module that defines it
_EXPORTS = {
    "Camera": "camera", "Light": "scene", "Material": "scene", "Mesh": "meshes",
    "MeshError": "meshes", "MODES": "shading", "ProgressiveRenderer": "progressive",
    "RenderResult": "render", "Scene": "scene", "SceneError": "scenefile", "View": "render",
    "load_scene": "scenefile", "render": "render",
}

__all__ = sorted(_EXPORTS)

__version__ = "0.1.0"


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'raycaster' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """Keeps ``raycaster.render`` the function: importing the submodule of the same
    name would otherwise set the package's attribute to the module (the submodule stays
    in ``sys.modules`` and ``from raycaster.render import View`` works as ever)."""

    def __setattr__(self, name: str, value) -> None:
        if name == "render" and isinstance(value, types.ModuleType):
            value = value.render
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
