"""Where the MJCF models live: the one place that knows the path of ``models/``.

In a source checkout the models are in ``models/`` beside the package; an installed copy
(wheel or ``pip install .``) carries them as the package data ``mjtraction.models``
(pyproject.toml maps that package to the ``models/`` folder), i.e. in ``mjtraction/models/``.
The installed location is tried first, then the checkout's; nothing depends on the working
directory. MuJoCo needs real files (scene.xml includes cart.xml by relative path), so a
zipped install is not supported.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["cart4_path", "cart_path", "model_dir", "scene4_path", "scene_path"]


def model_dir() -> Path:
    """The folder holding ``cart.xml`` and ``scene.xml`` (and the four-wheel cart's
    ``cart4.xml``, ``scene4.xml``)."""
    here = Path(__file__).resolve().parent
    candidates = (here / "models", here.parent / "models")  # installed, then source checkout
    for root in candidates:
        if (root / "scene.xml").is_file() and (root / "cart.xml").is_file():
            return root
    raise FileNotFoundError(
        "MuJoCo models (scene.xml, cart.xml) not found in "
        f"{' or '.join(str(c) for c in candidates)}: reinstall mjtraction "
        "(the wheel must ship mjtraction/models/*.xml)"
    )


def scene_path() -> Path:
    """The scene (floor, light, cameras) that includes the cart: what simulations load."""
    return model_dir() / "scene.xml"


def cart_path() -> Path:
    """The cart alone (bodies, joints, actuator, sensors), for embedding in other scenes."""
    return model_dir() / "cart.xml"


def scene4_path() -> Path:
    """The four-wheel cart's scene (floor, light, cameras; includes ``cart4.xml``)."""
    return _existing(model_dir() / "scene4.xml")


def cart4_path() -> Path:
    """The four-wheel cart alone (mjtraction.vehicles builds it from its scene)."""
    return _existing(model_dir() / "cart4.xml")


def _existing(path: Path) -> Path:
    if not path.is_file():
        raise FileNotFoundError(
            f"MuJoCo model {path.name} not found in {path.parent}: reinstall mjtraction "
            "(the wheel must ship mjtraction/models/*.xml)"
        )
    return path
