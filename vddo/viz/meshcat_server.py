"""meshcat's server (``python -m vddo.viz.meshcat_server``) with its web server bound to
127.0.0.1 only: meshcat's own ``app.listen(port)`` listens on every interface, while its ZeroMQ
socket already binds 127.0.0.1. The rest is meshcat's ``zmqserver.main`` unchanged."""

from __future__ import annotations

import tornado.web

HOST = "127.0.0.1"
_listen = tornado.web.Application.listen


def _listen_local(self, port, address=HOST, **kwargs):
    return _listen(self, port, address=address, **kwargs)


def main() -> None:
    from meshcat.servers import zmqserver

    tornado.web.Application.listen = _listen_local  # this process only
    zmqserver.main()


if __name__ == "__main__":
    main()
