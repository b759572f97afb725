"""What a run starts from: a library object, a user's mesh (simulated), or a sensor cloud.

Mesh and cloud files are copied into the session (`inputs/`) with their sha256, so a
session stays reproducible after the user's file changes or moves.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

from ovgrasp_studio import atomic
from ovgrasp_studio.errors import InvalidInputError, NotFoundError, OvgraspError

# a part name becomes a file name (inputs/part-NAME.stl) and a label: no '/', no '..'
PART_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
MAX_SCENE_OBJECTS = 4
MAX_CLOUD_POINTS = 2_000_000     # about a minute of farthest-point sampling on this machine


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _existing(path) -> Path:
    path = Path(path).expanduser()
    if path.is_dir():
        raise InvalidInputError(f"{path} is a folder, not a file", hint="pass the mesh or cloud file inside it")
    if not path.is_file():
        raise NotFoundError(f"no such file: {path}", hint="check the path (relative paths start at the current folder)")
    return path.resolve()


def check_part_name(name) -> str:
    if not isinstance(name, str) or not PART_NAME.match(name):
        raise InvalidInputError(f"part name {name!r} is not a plain name",
                                hint="use letters, digits, '-' and '_' (e.g. --part handle=handle.stl)")
    return name


@dataclass(frozen=True)
class Source:
    kind: str                  # "object" | "mesh" | "points"
    inputs: dict               # JSON-able, hashed into every stage

    @property
    def has_ground_truth(self) -> bool:
        """Simulation and part ground truth exist for meshes, not for sensor clouds."""
        return self.kind != "points"

    # No table_z here: the table's height and normal come from the scene segmentation's plane
    # fit (pipeline/segment_scene.py, StageFiles.table_z()), for every kind of source alike.

    @property
    def object_names(self) -> list[str]:
        """The library objects in the scene (one, or 1-4 with ``library([...])``); [] for others."""
        if self.kind != "object":
            return []
        return list(self.inputs.get("objects") or [self.inputs["object"]])

    @property
    def label(self) -> str:
        if self.inputs.get("objects"):
            return "+".join(self.inputs["objects"])
        return self.inputs.get("object") or Path(self.inputs.get("mesh") or self.inputs.get("points")).stem

    @classmethod
    def library(cls, name) -> "Source":
        """One library object (a name), or a scene of 1-4 (a list of names; one name in a list is
        the same source as the name alone)."""
        from ovgrasp_studio.objects.library import load_object

        names = [name] if isinstance(name, str) else list(name)
        if not 1 <= len(names) <= MAX_SCENE_OBJECTS:
            raise InvalidInputError(f"a scene holds 1 to {MAX_SCENE_OBJECTS} objects, got {len(names)}",
                                    hint="e.g. --object mug/003 --object bowl/041")
        objs = [load_object(n) for n in names]   # unknown names fail here, before a session exists
        if len({o.name for o in objs}) < len(objs):
            raise InvalidInputError("the scene names one object twice",
                                    hint="each --object once; pick another instance, e.g. mug/004")
        if len(objs) == 1:
            return cls("object", {"source": "object", "object": objs[0].name, "mesh_hash": objs[0].mesh_hash})
        return cls("object", {"source": "object", "objects": [o.name for o in objs],
                              "mesh_hashes": [o.mesh_hash for o in objs]})

    def check_instruction(self, target) -> None:
        """A library object's instruction must name that object's category when the parser knows the
        word it names: "grasp the bottle by its neck" on mug/003 is refused, not run. A word the
        vocabulary does not know ("the mallet", "the carafe") passes: it may well name the object
        in front of the camera, and only the scorer can tell (open vocabulary)."""
        if self.kind != "object":
            return
        from ovgrasp_studio.grounding.vocabulary import VOCABULARY
        from ovgrasp_studio.objects.library import load_object

        names = self.object_names
        categories = [load_object(n).category for n in names]
        known = [c for c in categories if c in VOCABULARY]
        if known and len(known) == len(categories) and target.object not in categories \
                and not _reads_as_a_noun(target):
            if len(names) == 1:
                raise InvalidInputError(
                    f"the instruction asks for a {target.object}, but the scene holds {names[0]} "
                    f"(a {categories[0]})", hint=f"name the {categories[0]} (e.g. 'grasp the {categories[0]} by its ...'), "
                    "or pick an object of that category")
            raise InvalidInputError(f"the instruction asks for a {target.object}, but the scene holds "
                                    f"{', '.join(names)} ({', '.join(categories)})",
                                    hint="name one of the objects in the scene")

    @classmethod
    def mesh(cls, path, parts: dict[str, str] | None = None, scale: float = 1.0) -> "Source":
        from ovgrasp_studio.objects.importer import import_mesh

        mesh = _existing(path)
        part_paths = {check_part_name(name): _existing(p) for name, p in (parts or {}).items()}
        import_mesh(mesh, scale=scale, parts=part_paths or None)   # validate now: a clear error, no session
        return cls("mesh", {"source": "mesh", "mesh": str(mesh), "scale": scale,
                            "parts": {k: str(v) for k, v in part_paths.items()},
                            "sha256": {"mesh": _sha256(mesh), **{k: _sha256(v) for k, v in part_paths.items()}}})

    @classmethod
    def points(cls, path) -> "Source":
        from ovgrasp_studio.perception.io import read_cloud

        cloud_path = _existing(path)
        cloud = read_cloud(cloud_path)   # validate now
        if len(cloud) > MAX_CLOUD_POINTS:
            raise InvalidInputError(
                f"{cloud_path} holds {len(cloud):,} points; at most {MAX_CLOUD_POINTS:,} are read "
                "(farthest-point sampling to 4096 points grows with the cloud: 10 M points took 4.5 min here)",
                hint="downsample it first, e.g. open3d's voxel_down_sample(0.002), then pass the result")
        return cls("points", {"source": "points", "points": str(cloud_path), "sha256": _sha256(cloud_path)})

    def _files(self) -> list[tuple[str, str, str, str]]:
        """(manifest key, part name or None, original path, sha256) of every user file."""
        sha = self.inputs.get("sha256")
        files = [(f"{key}_copy", None, self.inputs[key], sha if isinstance(sha, str) else (sha or {}).get(key))
                 for key in ("mesh", "points") if key in self.inputs]
        files += [("parts_copy", name, path, (sha or {}).get(name))
                  for name, path in (self.inputs.get("parts") or {}).items()]
        return files

    def copy_into(self, session) -> None:
        """Keep the user's files with the session; inputs then point at the copies. Each copy is
        atomic and checked against the sha256 taken when the file was read, so a killed copy
        leaves no part-file and a file changed meanwhile is refused."""
        inputs = session.manifest["inputs"]
        for key, name, original, sha in self._files():
            suffix = Path(original).suffix
            rel = f"inputs/part-{check_part_name(name)}{suffix}" if name else f"inputs/{Path(original).name}"
            target = session.path / rel
            atomic.copy_file(original, target, root=session.store.root)
            if sha and _sha256(target) != sha:
                target.unlink()
                raise InvalidInputError(f"{original} changed while this run was reading it",
                                        hint="run again once the file is no longer being written")
            if name:
                inputs.setdefault("parts_copy", {})[name] = rel
            else:
                inputs[key] = rel

    def copies_missing(self, session_path) -> list[str]:
        """The user files whose copy in the session was never finished (a run killed while copying)."""
        missing = []
        for key, name, original, _ in self._files():
            rel = (self.inputs.get(key) or {}).get(name) if name else self.inputs.get(key)
            if not isinstance(rel, str) or not (Path(session_path) / rel).is_file():
                missing.append(original)
        return missing

    def ensure_copies(self, session) -> None:
        """Finish a killed run's input copies from the originals, if they are still the same files."""
        missing = self.copies_missing(session.path)
        if not missing:
            return
        changed = [p for key, name, p, sha in self._files() if p in missing
                   and (not Path(p).is_file() or (sha and _sha256(Path(p)) != sha))]
        if changed:
            raise OvgraspError(f"session {session.id} has no finished copy of {changed[0]}, and that file "
                               "is gone or has changed since the run started",
                               hint="start a new run from the file (its copy is what a session resumes from)")
        self.copy_into(session)
        session.save_manifest()

    def object_model(self, session_path=None):
        """The ObjectModel behind the run (None for sensor clouds).

        With ``session_path`` a user mesh is read from the session's own copies, so the
        session does not depend on the user's files staying where they were.
        """
        if self.kind == "object":
            return self.object_models()[0]
        if self.kind == "mesh":
            from ovgrasp_studio.objects.importer import import_mesh

            mesh, parts = self.inputs["mesh"], dict(self.inputs.get("parts") or {})
            if session_path is not None and "mesh_copy" in self.inputs and self.copies_missing(session_path):
                raise OvgraspError(f"the session's copies of {', '.join(self.copies_missing(session_path))} "
                                   "were never finished (the run was killed while copying)",
                                   hint="`ovgrasp-studio run --resume SESSION` finishes them from the originals")
            if session_path is not None and "mesh_copy" in self.inputs:
                mesh = Path(session_path) / self.inputs["mesh_copy"]
                parts = {k: Path(session_path) / v for k, v in self.inputs.get("parts_copy", {}).items()}
            return import_mesh(mesh, scale=self.inputs["scale"], parts=parts or None)
        return None

    def object_models(self, session_path=None) -> list:
        """Every object of the scene, in scene order (the object ids of the ground truth)."""
        if self.kind == "object":
            from ovgrasp_studio.objects.library import load_object

            return [load_object(n) for n in self.object_names]
        model = self.object_model(session_path)
        return [] if model is None else [model]

    @classmethod
    def from_inputs(cls, inputs: dict) -> "Source":
        kind = inputs.get("source")
        if kind not in ("object", "mesh", "points"):
            raise InvalidInputError(f"session inputs have no valid source ({kind!r})")
        return cls(kind, dict(inputs))


def _reads_as_a_noun(target) -> bool:
    """An object word the vocabulary does not know but that may name the object in front of the
    camera ("the mallet", "the egg flip"); words with a preposition in them are no noun phrase
    ("dance with me" reads "dance with") and are refused as before."""
    from ovgrasp_studio.grounding.vocabulary import PART_PREPOSITIONS, REFERENCE_WORDS

    words = str(target.object).split()
    return not target.object_known and bool(words) and \
        not any(w in PART_PREPOSITIONS or w in REFERENCE_WORDS for w in words)
