"""COLLADA meshes as meshcat's viewer draws them, and what vddo changes so that it draws them
where Pinocchio places them.

meshcat's viewer parses a ``.dae`` with three.js' ColladaLoader and merges the meshes of its
scene into one geometry (``merge_geometries`` in its bundle), with one group per mesh. Two
things of the file get lost on the way:

- a mesh with several materials (one ``<geometry>`` holding several ``<triangles>`` blocks)
  becomes one group whose material is itself a list, which three.js cannot draw: that part of
  the file disappears whenever the file holds more than one mesh. The UR5's shoulder, upper arm
  and wrists are such files: the grey body of each wrist was missing, and the blue caps and dark
  rings were left floating beside the forearm. :func:`split_materials` gives every material its
  own geometry, and the viewer then draws them all.
- the file's ``<unit meter="…">``: the loader applies it to the scene's scale without updating
  the scene's matrix, which is all the merge reads. ROS' viewers honour the unit (RViz rescales
  by it) and ignore ``<up_axis>`` (the vertices are in the link frame), and so does vddo:
  :func:`unit` is folded into the object's matrix; the up axis stays ignored, as the viewer
  already does.
"""

from __future__ import annotations

import copy
import re
import xml.etree.ElementTree as ET

NS = "http://www.collada.org/2005/11/COLLADASchema"
_Q = f"{{{NS}}}"
# the primitive blocks of a <mesh> that carry one material each
_PRIMITIVES = ("triangles", "polylist", "polygons", "tristrips", "trifans", "lines", "linestrips")
_UNIT = re.compile(r"<unit\b[^>]*\bmeter\s*=\s*\"([^\"]+)\"")


def unit(text: str) -> float:
    """The file's ``<unit meter=…>`` [m per file unit]; 1 where none is given or it is not a
    positive finite number."""
    m = _UNIT.search(text[:20000])  # the <asset> block comes first
    try:
        u = float(m.group(1)) if m else 1.0
    except ValueError:
        return 1.0
    return u if 0.0 < u < float("inf") else 1.0


def _meshes(root) -> int:
    """How many three.js meshes the loader makes: one per instanced geometry and primitive kind
    (several blocks of one kind share one mesh, with groups)."""
    kinds = {}
    for g in root.iter(_Q + "geometry"):
        mesh = g.find(_Q + "mesh")
        if mesh is not None:
            kinds[g.get("id")] = {c.tag for c in mesh if c.tag[len(_Q) :] in _PRIMITIVES}
    return sum(
        len(kinds.get((inst.get("url") or "").lstrip("#"), ()))
        for inst in root.iter(_Q + "instance_geometry")
    )


def split_materials(text: str) -> str:
    """``text`` with each multi-material geometry split into one geometry per primitive block
    (its sources copied to each: the loader reads a geometry's sources only), and each of its
    instances into one instance per block with the same material bindings, where the viewer
    would otherwise lose parts (see the module docstring). Files it need not or cannot change
    come back as they are."""
    if text.count("<triangles") + text.count("<polylist") + text.count("<polygons") < 2:
        return text
    try:
        ET.register_namespace("", NS)
        root = ET.fromstring(text)
    except ET.ParseError:  # three.js' loader may still read it: leave it to the viewer
        return text
    if _meshes(root) < 2:  # a single mesh keeps its groups and its list of materials
        return text
    split = {}  # geometry id -> ids of its one-block copies
    for lib in root.iter(_Q + "library_geometries"):
        for g in list(lib):
            mesh = g.find(_Q + "mesh")
            if mesh is None:
                continue
            blocks = [c for c in mesh if c.tag[len(_Q) :] in _PRIMITIVES]
            if len(blocks) < 2:
                continue
            ids = []
            at = list(lib).index(g)
            for k, block in enumerate(blocks):
                part = copy.deepcopy(g)
                pmesh = part.find(_Q + "mesh")
                for c in list(pmesh):
                    if c.tag[len(_Q) :] in _PRIMITIVES:
                        pmesh.remove(c)
                pmesh.append(copy.deepcopy(block))
                part.set("id", f"{g.get('id')}-vddo{k}")
                ids.append(part.get("id"))
                lib.insert(at + 1 + k, part)
            lib.remove(g)
            split[g.get("id")] = ids
    if not split:
        return text
    for parent in root.iter():
        for k, inst in reversed(list(enumerate(parent))):
            if inst.tag != _Q + "instance_geometry":
                continue
            ids = split.get((inst.get("url") or "").lstrip("#"))
            if not ids:
                continue
            parent.remove(inst)
            for j, pid in enumerate(ids):
                part = copy.deepcopy(inst)
                part.set("url", f"#{pid}")
                parent.insert(k + j, part)
    return ET.tostring(root, encoding="unicode")
