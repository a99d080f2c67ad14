"""sizingwb: neighborhood-based element sizing control for FreeCAD surface meshing.

An implementation of Owen & Saigal, "Neighborhood-Based Element Sizing Control
for Finite Element Surface Meshing" (IMR 1997) as a FreeCAD workbench.

Importing this package never imports FreeCAD: ``import sizingwb`` and
``import sizingwb.core`` work in any Python 3.10+ that has numpy. The macro
API (``SizingField``, ``mesh``, ``MeshResult``) lives in :mod:`sizingwb.api`
and is loaded on first attribute access, so only code that uses it pays for
FreeCAD.
"""

__version__ = "0.1.0"

# Names re-exported lazily from sizingwb.api (PEP 562 module __getattr__).
_API_NAMES = ("SizingField", "mesh", "MeshResult")

__all__ = ["__version__", *_API_NAMES]


def __getattr__(name):
    if name in _API_NAMES:
        from importlib import import_module

        api = import_module(".api", __name__)
        value = getattr(api, name)
        globals()[name] = value  # later look-ups skip this hook
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API_NAMES))
