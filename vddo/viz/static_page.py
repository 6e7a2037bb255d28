"""meshcat's static page written in this process, with no server and no socket.

meshcat's own ``Visualizer.static_html()`` needs its server: a subprocess listening on every
interface (port 7000 and up) for as long as the page is built, whose scene tree is what the page
replays. :class:`RecordingWindow` stands in for meshcat's ``ViewerWindow``: it keeps the same
scene tree (``meshcat.servers.tree``) fed with the same msgpack bytes the server would receive,
with the server's rules, and writes the page the server's ``get_scene`` writes, byte for byte
(tests/test_page.py compares the two).
"""

from __future__ import annotations

import base64
from pathlib import Path

VIEWER_JS = "main.min.js"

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
        import umsgpack

        data = command.lower()
        self.receive(data["type"], data["path"], umsgpack.packb(data))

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

        parts = []
        for node in walk(self.tree):
            if node.object is not None:
                parts.append(_command(node.object))
            parts += [_command(p) for p in node.properties]
            if node.transform is not None:
                parts.append(_command(node.transform))
            if node.animation is not None:
                parts.append(_command(node.animation))
        return _PAGE.format(mainminjs=viewer_js(), commands="".join(parts))

    def get_image(self):
        raise ValueError("a recorded page has no browser to capture an image from")


def recorder():
    """A ``meshcat.Visualizer`` drawing into a fresh :class:`RecordingWindow`."""
    import meshcat

    return meshcat.Visualizer(window=RecordingWindow())
