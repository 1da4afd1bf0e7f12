"""Robot description files as they are shipped, prepared for MuJoCo's compiler (which still
does the parsing): a URDF's ``package://`` and relative mesh names resolved, the geometry
MuJoCo cannot read dropped (kinematics need none), its fixed links kept as bodies.

A ROS package ``package://NAME/rest`` is looked for, in this order, in the folders
`package_dirs` names, in those of the environment variable ROS_PACKAGE_PATH, and in the
file's own ancestor folders: a folder named NAME, or a folder with a subfolder NAME. Visual
geometry is never kept (nothing here draws it); collision meshes are kept where their file
is found and MuJoCo reads its format (STL, OBJ, MSH), and dropped otherwise (COLLADA
``.dae``, a missing file) or when ``meshes=False``. MuJoCo fuses a URDF's fixed links into
their parents by default, so a flange or a tool frame would vanish; the prepared file asks it
not to (``fusestatic="false"``), so every link can be a sensed point. Inertias are replaced
by small diagonal ones (many shipped ones are not positive definite, which MuJoCo refuses;
the kinematics read only where each centre of mass is, which stays).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import SurereachError

__all__ = ["MESH_SUFFIXES", "package_roots", "resolve_uri", "prepare_urdf"]

MESH_SUFFIXES = (".stl", ".obj", ".msh")
"""The mesh formats MuJoCo reads."""


def package_roots(name: str, file: Path, package_dirs=()) -> list[Path]:
    """The candidate folders of the ROS package `name`, in the order they are tried."""
    folders = [Path(d) for d in package_dirs]
    folders += [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    folders += list(Path(file).resolve().parents)
    out = []
    for d in folders:
        for candidate in ((d,) if d.name == name else ()) + (d / name,):
            if candidate.is_dir() and candidate not in out:
                out.append(candidate)
    return out


def resolve_uri(uri: str, file: Path, package_dirs=()) -> Path | None:
    """The file a URDF's filename attribute names (``package://NAME/...``, ``file://...``, or
    a path relative to the URDF's folder), or None when it is not found."""
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://"):].partition("/")
        for root in package_roots(name, file, package_dirs):
            if (root / rest).is_file():
                return (root / rest).resolve()
        return None
    path = Path(uri[len("file://"):] if uri.startswith("file://") else uri)
    path = path if path.is_absolute() else Path(file).parent / path
    return path.resolve() if path.is_file() else None


def prepare_urdf(path: Path, package_dirs=(), meshes: bool = True) -> str | None:
    """The URDF at `path` as MuJoCo should compile it (see the module docstring), as text;
    None when the file is not a URDF (its root element is not ``robot``)."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise SurereachError(f"{str(path)!r} is not readable XML: {exc}") from None
    if root.tag != "robot":
        return None
    for link in root.iter("link"):
        for element in list(link):
            if element.tag == "visual":
                link.remove(element)
            elif element.tag == "collision":
                mesh = element.find("geometry/mesh")
                if mesh is None:
                    continue
                found = resolve_uri(mesh.get("filename", ""), path, package_dirs) if meshes else None
                if found is None or found.suffix.lower() not in MESH_SUFFIXES:
                    link.remove(element)
                else:
                    mesh.set("filename", str(found))
    for inertia in root.iter("inertia"):
        # the kinematics never read an inertia, and MuJoCo refuses many shipped ones (not
        # positive definite): a small diagonal one keeps every centre of mass where it is
        for key, value in (("ixx", "1e-6"), ("iyy", "1e-6"), ("izz", "1e-6"), ("ixy", "0"), ("ixz", "0"), ("iyz", "0")):
            inertia.set(key, value)
    extension = root.find("mujoco")
    if extension is None:
        extension = ET.SubElement(root, "mujoco")
    compiler = extension.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(extension, "compiler")
    # fixed links stay bodies; mesh names are the absolute paths written above; a body
    # without mass is given a little (MuJoCo's dynamics refuse it; the kinematics never read it)
    for key, value in (("fusestatic", "false"), ("strippath", "false"), ("discardvisual", "true"),
                       ("boundmass", "1e-9"), ("boundinertia", "1e-12")):
        compiler.set(key, value)
    return ET.tostring(root, encoding="unicode")
