"""The meshcat server process of a :class:`~wamopt.viz.ViewerSession`.

Run as ``python -m wamopt.viz._server --host HOST --parent PID``. It differs from
``meshcat.servers.zmqserver`` in two ways:

* the web server listens on ``HOST`` only (meshcat's own listens on every interface,
  whatever URL it prints); the ZeroMQ command socket always stays on 127.0.0.1;
* it ends with its parent: on Linux the kernel sends it SIGTERM when the parent dies
  (``PR_SET_PDEATHSIG``); elsewhere, and as a fallback, it polls its parent's pid.

Like meshcat's server it prints ``zmq_url=…`` and ``web_url=…`` on stdout once listening.
"""

from __future__ import annotations

import argparse
import ctypes
import ipaddress
import os
import signal
import sys

#: prctl(2) option: the signal this process gets when its parent (thread) exits.
PR_SET_PDEATHSIG = 1


def web_url(host: str, port: int) -> str:
    """The address a browser on this machine opens for a server listening on ``host``."""
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return f"http://{host}:{port}/static/"
    if ip.is_unspecified:  # listening on every interface: reach it through loopback
        ip = ipaddress.ip_address("127.0.0.1" if ip.version == 4 else "::1")
    shown = f"[{ip}]" if ip.version == 6 else str(ip)
    return f"http://{shown}:{port}/static/"


def _die_with_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the poll remains
            pass
    if os.getppid() != parent:  # the parent died before the death signal was armed
        sys.exit(0)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m wamopt.viz._server")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--parent", type=int, required=True)
    args = parser.parse_args(argv)
    _die_with_parent(args.parent)

    import tornado.ioloop
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class Bridge(ZMQWebSocketBridge):
        """meshcat's bridge with the web server bound to ``host`` alone."""

        def __init__(self, host: str) -> None:
            self._web_host = host
            super().__init__(host="127.0.0.1")  # the ZeroMQ socket: loopback only
            self.web_url = web_url(host, self.fileserver_port)

        def make_app(self):  # meshcat's method, called by its __init__
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kw: listen(port, address=self._web_host, **kw)
            return app

    bridge = Bridge(args.host)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    # Nobody reads the pipes from now on; meshcat logs every browser connection.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)

    def watch_parent() -> None:
        if os.getppid() != args.parent:
            tornado.ioloop.IOLoop.current().stop()

    tornado.ioloop.PeriodicCallback(watch_parent, 1000).start()
    bridge.run()


if __name__ == "__main__":
    main()
