"""Object library: procedural part-labelled categories, packaged meshes, user imports."""

from ovgrasp_studio.objects.model import ObjectModel

__all__ = ["ObjectModel"]
