"""Where a URDF's meshes are on disk, and whether MuJoCo can load them.

A mesh ``filename`` is ``package://NAME/rest``, ``file:///abs/path`` or a path relative
to the URDF. ``package://NAME`` is looked up, in this order and never on the network:

1. the folders given for NAME (``--package-dir NAME=DIR``, ``package_dirs``);
2. ``ROS_PACKAGE_PATH``: each entry that is NAME's folder itself (its name is NAME or its
   ``package.xml`` names NAME), or has such a folder up to three levels down, as ``rospack``
   crawls it;
3. the URDF's own folder tree: each ancestor folder that is NAME's folder, or has a
   sub-folder that is (a catkin or colcon workspace's ``src`` holds packages side by side).

MuJoCo loads binary STL, OBJ and MSH meshes; other formats (COLLADA ``.dae`` is the common
one in ROS descriptions), ASCII or damaged STL files and Git LFS pointers in place of the
mesh are reported as skipped with the reason.
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

#: Mesh formats MuJoCo's compiler reads.
LOADABLE = (".stl", ".obj", ".msh")
_CRAWL_DEPTH = 3


@dataclasses.dataclass(frozen=True)
class MeshRef:
    """One mesh a URDF names, and what became of it.

    Attributes:
        link: The link that carries it.
        role: ``"visual"`` or ``"collision"``.
        source: The filename as the URDF writes it.
        path: The local file MuJoCo loads, or ``""`` if skipped.
        reason: Why it is skipped (``""`` if loaded).
    """

    link: str
    role: str
    source: str
    path: str = ""
    reason: str = ""


def _package_name(folder: Path) -> str:
    """The ``<name>`` in ``folder/package.xml``, else ``""``."""
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return ""
    try:
        match = re.search(r"<name>\s*([^<\s]+)\s*</name>", manifest.read_text(errors="replace"))
    except OSError:
        return ""
    return match.group(1) if match else ""


def _is_package(folder: Path, name: str) -> bool:
    return folder.is_dir() and (folder.name == name or _package_name(folder) == name)


def _crawl(folder: Path, name: str, depth: int) -> Path | None:
    if _is_package(folder, name):
        return folder
    if depth == 0 or not folder.is_dir():
        return None
    try:
        children = sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError:
        return None
    for child in children:
        found = _crawl(child, name, depth - 1)
        if found is not None:
            return found
    return None


def _stl_problem(path: Path) -> str:
    """Why MuJoCo would refuse an STL file (it reads binary STL only), or ``""``."""
    try:
        with path.open("rb") as handle:
            head = handle.read(84)
        size = path.stat().st_size
    except OSError as exc:
        return f"file '{path}' cannot be read ({exc.strerror})"
    if head.startswith(b"version https://git-lfs"):
        return "a Git LFS pointer, not the mesh (run git lfs pull)"
    faces = int.from_bytes(head[80:84], "little") if len(head) == 84 else -1
    if faces >= 1 and size == 84 + 50 * faces:
        return ""
    return "an ASCII or damaged STL (MuJoCo reads binary STL)" if head.startswith(b"solid") else "not a binary STL"


class PackageResolver:
    """Finds ``package://`` folders for one URDF, remembering what it found.

    Args:
        urdf_dir: The URDF's folder (its ancestors are searched last).
        package_dirs: Explicit folders by package name (searched first). A name with a
            slash (``example-robot-data/robots``) maps that prefix of the path.
    """

    def __init__(self, urdf_dir: Path, package_dirs: dict[str, Path] | None = None) -> None:
        self.urdf_dir = urdf_dir.resolve()
        self.package_dirs = {k.strip("/"): Path(v) for k, v in (package_dirs or {}).items()}
        self._cache: dict[str, Path | None] = {}

    def package(self, name: str) -> Path | None:
        """The folder of package ``name``, or None if it is not found locally."""
        if name not in self._cache:
            self._cache[name] = self._find(name)
        return self._cache[name]

    def _find(self, name: str) -> Path | None:
        if name in self.package_dirs:
            return self.package_dirs[name]
        for entry in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
            found = _crawl(Path(entry), name, _CRAWL_DEPTH)
            if found is not None:
                return found
        for ancestor in (self.urdf_dir, *self.urdf_dir.parents):
            if _is_package(ancestor, name):
                return ancestor
            sibling = ancestor / name
            if sibling.is_dir():
                return sibling
        return None

    def resolve(self, link: str, role: str, source: str) -> MeshRef:
        """Where mesh ``source`` of ``link`` is, and whether MuJoCo can load it."""
        if source.startswith("package://"):
            rest = source[len("package://") :]
            candidate = None
            for prefix, folder in self.package_dirs.items():  # an explicit prefix with a slash first
                if "/" in prefix and rest.startswith(prefix + "/"):
                    candidate = folder / rest[len(prefix) + 1 :]
                    break
            if candidate is None:
                name, _, inner = rest.partition("/")
                folder = self.package(name)
                if folder is None:
                    return MeshRef(link, role, source, reason=f"package '{name}' not found (--package-dir {name}=DIR)")
                candidate = folder / inner
        elif source.startswith("file://"):
            candidate = Path(source[len("file://") :])
        else:
            candidate = self.urdf_dir / source
        if candidate.suffix.lower() not in LOADABLE:
            kind = candidate.suffix or "extension-less"
            return MeshRef(link, role, source, reason=f"MuJoCo cannot load {kind} meshes")
        if not candidate.is_file():
            return MeshRef(link, role, source, reason=f"file '{candidate}' does not exist")
        problem = _stl_problem(candidate) if candidate.suffix.lower() == ".stl" else ""
        if problem:
            return MeshRef(link, role, source, reason=problem)
        return MeshRef(link, role, source, path=str(candidate))


def summary(meshes: list[MeshRef]) -> list[str]:
    """One line per role and reason for the skipped meshes (the warnings say each once)."""
    groups: dict[tuple[str, str], list[MeshRef]] = {}
    for mesh in meshes:
        if not mesh.path:
            kind = mesh.reason.split(" (")[0] if mesh.reason.startswith("package") else mesh.reason
            if mesh.reason.startswith("file") and mesh.reason.endswith("does not exist"):
                kind = "files do not exist"
            groups.setdefault((mesh.role, kind), []).append(mesh)
    lines = []
    for (role, kind), refs in groups.items():
        effect = "left out (not part of the physics)" if role == "visual" else "left out: those links have no contact"
        links = sorted({m.link for m in refs})
        where = ", ".join(links) if len(links) <= 4 else f"{len(links)} links ({', '.join(links[:3])}, ...)"
        lines.append(f"{len(refs)} {role} mesh(es) of {where} not loaded ({kind}): {effect}")
    return lines
