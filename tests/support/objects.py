"""Measuring a library object against its category's stated size ranges (the object tests)."""


def measured(obj, key: str) -> float:
    """An extent ("x", "y", "z"), the smaller horizontal extent ("xy_min"), or a builder dim."""
    ext = obj.mesh.extents
    if key in ("x", "y", "z"):
        return ext["xyz".index(key)]
    if key == "xy_min":
        return min(ext[0], ext[1])
    return obj.meta["dims"][key]
