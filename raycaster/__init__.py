"""raycaster: the headless ray-casting core (numpy + Embree). Never imports GL."""
from .camera import Camera
from .meshes import Mesh, MeshError
from .progressive import ProgressiveRenderer
from .render import RenderResult, View, render
from .scene import Hits, Light, Material, Scene
from .scenefile import SceneError, load_scene
from .shading import MODES

__all__ = [
    "Camera", "Hits", "Light", "Material", "Mesh", "MeshError", "MODES", "ProgressiveRenderer",
    "RenderResult", "Scene", "SceneError", "View", "load_scene", "render",
]

__version__ = "0.1.0"
