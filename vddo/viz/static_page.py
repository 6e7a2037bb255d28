"""meshcat's static page written in this process, with no server and no socket.

meshcat's own ``Visualizer.static_html()`` needs its server: a subprocess listening on every
interface (port 7000 and up) for as long as the page is built, whose scene tree is what the page
replays. :class:`RecordingWindow` stands in for meshcat's ``ViewerWindow``: it keeps the same
scene tree (``meshcat.servers.tree``) fed with the same msgpack bytes the server would receive,
with the server's rules, and writes the page the server's ``get_scene`` writes, byte for byte
(tests/viz/test_page.py compares the two) — but for one thing: each mesh file (and texture) is
embedded once (:class:`Blobs`), where the server's page carries it once per geometry that uses
it (TALOS' 52 visuals draw 40 files; iCub's…).
"""

from __future__ import annotations

import base64
import hashlib
from pathlib import Path

import umsgpack

try:  # the C packer (a dependency of dask's distributed): the same bytes, 15 times faster
    import msgpack
except ImportError:  # pragma: no cover - meshcat's own pure-Python packer
    msgpack = None

VIEWER_JS = "main.min.js"


def _ext(obj):
    if isinstance(obj, umsgpack.Ext):  # meshcat packs numpy arrays as umsgpack's extension type
        return msgpack.ExtType(obj.type, obj.data)
    raise TypeError(f"cannot pack {type(obj).__name__}")


def packb(obj) -> bytes:
    """``umsgpack.packb(obj)``, byte for byte (what meshcat's client sends its server), by the
    C packer where it is installed: pure-Python packing was a third of a default page's cost."""
    if msgpack is None:
        return umsgpack.packb(obj)
    return msgpack.packb(obj, use_bin_type=True, default=_ext)


def unpackb(data: bytes):
    """``umsgpack.unpackb(data)`` (extension types as ``umsgpack.Ext``), by the C unpacker
    where it is installed."""
    if msgpack is None:
        return umsgpack.unpackb(data)
    return msgpack.unpackb(data, raw=False, ext_hook=umsgpack.Ext, strict_map_key=False)


# meshcat 0.3's zmqserver.ZMQWebSocketBridge.handle_zmq("get_scene") template, whitespace included
_PAGE = """
                <!DOCTYPE html>
                <html>
                    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
                    <body>
                        <div id="meshcat-pane">
                        </div>
                        <script>
                            {mainminjs}
                        </script>
                        <script>
                            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
                            {commands}
                        </script>
                         <style>
                            body {{margin: 0; }}
                            #meshcat-pane {{
                                width: 100vw;
                                height: 100vh;
                                overflow: hidden;
                            }}
                        </style>
                        <script id="embedded-json"></script>
                    </body>
                </html>
            """


def viewer_js() -> str:
    """The viewer's JavaScript bundle shipped in the meshcat package (what the page inlines)."""
    import meshcat

    path = Path(meshcat.__file__).resolve().parent / "viewer" / "dist" / VIEWER_JS
    return path.read_text(encoding="utf-8")


def _command(data: bytes) -> str:
    # zmqserver.create_command: the viewer replays each packed command from a data: URL
    return """
fetch("data:application/octet-binary;base64,{}")
    .then(res => res.arrayBuffer())
    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));
    """.format(base64.b64encode(data).decode("utf-8"))


BLOB_MIN = 1024
"""Strings, byte strings and packed numpy arrays this long or longer in a ``set_object`` command
(mesh files, their textures, meshes sent as vertex arrays) are embedded once in the page and
referred to by index."""
_MARK = "\x00vddo-blob:"
_TYPED = range(17, 26)  # the extension codes meshcat's viewer reads as typed arrays

# the page's viewer fills the references back in before handling each command; a byte string
# gets a fresh copy each time (meshcat's STL loader reads its whole .buffer)
_FILL = """
(function () {{
  const blobs = [{blobs}];
  const kinds = [{kinds}];
  const typed = {{17: Int8Array, 18: Uint8Array, 19: Int16Array, 20: Uint16Array,
    21: Int32Array, 22: Uint32Array, 23: Float32Array, 24: Float64Array, 25: Uint8ClampedArray}};
  const cache = {{}};
  function blob(i) {{
    if (!(i in cache)) {{
      const bin = atob(blobs[i]);
      const u = new Uint8Array(bin.length);
      for (let k = 0; k < bin.length; k++) u[k] = bin.charCodeAt(k);
      cache[i] = kinds[i] === "s" ? new TextDecoder().decode(u) : u;
    }}
    if (kinds[i] === "s") return cache[i];
    const u = cache[i].slice();  // a fresh buffer of its own
    return kinds[i] === "b" ? u : new typed[kinds[i]](u.buffer);
  }}
  function fill(x) {{
    if (typeof x === "string") {{
      return x.startsWith("\\u0000vddo-blob:") ? blob(+x.slice(11)) : x;
    }}
    if (x && typeof x === "object" && !ArrayBuffer.isView(x)) {{
      for (const k in x) x[k] = fill(x[k]);
    }}
    return x;
  }}
  const handle = viewer.handle_command.bind(viewer);
  viewer.handle_command = (cmd) => handle(fill(cmd));
}})();
"""


class Blobs:
    """The large strings and byte strings of a page's ``set_object`` commands, each kept once:
    :meth:`take` swaps them for references (``"\\0vddo-blob:<i>"``), :meth:`script` is the
    table and the hook that puts them back in the viewer. A page without any is unchanged."""

    def __init__(self) -> None:
        self.index: dict[bytes, int] = {}
        # (kind: "s" text, "b" bytes or a msgpack extension code (a numpy array), payload)
        self.items: list[tuple[str | int, bytes]] = []

    def _ref(self, x):
        if isinstance(x, str) and len(x) >= BLOB_MIN:
            kind, raw = "s", x.encode("utf-8")
        elif isinstance(x, bytes) and len(x) >= BLOB_MIN:
            kind, raw = "b", x
        elif isinstance(x, umsgpack.Ext) and x.type in _TYPED and len(x.data) >= BLOB_MIN:
            kind, raw = x.type, x.data
        elif isinstance(x, dict):
            return {k: self._ref(v) for k, v in x.items()}
        elif isinstance(x, list):
            return [self._ref(v) for v in x]
        else:
            return x
        key = hashlib.sha256(str(kind).encode() + b":" + raw).digest()
        if key not in self.index:
            self.index[key] = len(self.items)
            self.items.append((kind, raw))
        return f"{_MARK}{self.index[key]}"

    def take(self, data: bytes) -> bytes:
        """The packed command ``data`` with its large values referred to (``data`` itself, byte
        for byte, where it has none)."""
        if len(data) < BLOB_MIN:
            return data
        cmd = unpackb(data)
        out = self._ref(cmd)
        return data if out == cmd else packb(out)

    def script(self) -> str:
        if not self.items:
            return ""
        table = ",".join(f'"{base64.b64encode(raw).decode()}"' for _, raw in self.items)
        kinds = ",".join(f'"{k}"' if isinstance(k, str) else str(k) for k, _ in self.items)
        return _FILL.format(blobs=table, kinds=kinds)


class RecordingWindow:
    """A meshcat window that keeps the scene in memory: ``meshcat.Visualizer(window=...)`` and
    Pinocchio's ``MeshcatVisualizer`` draw into it as into a server, and :meth:`get_scene`
    (``Visualizer.static_html()``) returns the self-contained page.

    The scene rules are the server's: a later ``set_transform`` or ``set_animation`` on a path
    replaces the earlier one, ``set_property`` appends, ``set_object`` replaces the object and
    drops the node's properties, ``delete`` removes the subtree (the whole scene at the root).
    """

    web_url = None  # nothing is served: there is no URL to open

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.commands = 0

    def send(self, command) -> None:
        data = command.lower()
        self.receive(data["type"], data["path"], packb(data))

    def receive(self, kind: str, path: str, data: bytes) -> None:
        """One command as the server receives it: its type, its path and its packed bytes."""
        from meshcat.servers.tree import SceneTree, find_node

        parts = [p for p in path.split("/") if p]
        self.commands += 1
        if kind == "set_transform":
            find_node(self.tree, parts).transform = data
        elif kind == "set_object":
            node = find_node(self.tree, parts)
            node.object, node.properties = data, []
        elif kind == "set_property":
            find_node(self.tree, parts).properties.append(data)
        elif kind == "set_animation":
            find_node(self.tree, parts).animation = data
        elif kind == "delete":
            if parts:
                parent = find_node(self.tree, parts[:-1])
                parent.pop(parts[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise ValueError(f"meshcat command {kind!r} cannot be recorded in a static page")

    def get_scene(self) -> str:
        """The static page: the viewer's bundle and every node's commands in tree order."""
        from meshcat.servers.tree import walk

        parts, blobs = [], Blobs()
        for node in walk(self.tree):
            if node.object is not None:
                parts.append(_command(blobs.take(node.object)))
            parts += [_command(p) for p in node.properties]
            if node.transform is not None:
                parts.append(_command(node.transform))
            if node.animation is not None:
                parts.append(_command(node.animation))
        return _PAGE.format(mainminjs=viewer_js(), commands=blobs.script() + "".join(parts))

    def get_image(self):
        raise ValueError("a recorded page has no browser to capture an image from")


def recorder():
    """A ``meshcat.Visualizer`` drawing into a fresh :class:`RecordingWindow`."""
    import meshcat

    return meshcat.Visualizer(window=RecordingWindow())
