"""Object library: procedural part-labelled categories, packaged meshes, user imports."""

from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.objects.library import ObjectInfo, categories, list_objects, load_object
from ovgrasp_studio.objects.importer import import_mesh
from ovgrasp_studio.objects.collision import convex_parts

__all__ = ["ObjectModel", "ObjectInfo", "categories", "list_objects", "load_object", "import_mesh", "convex_parts"]
