"""``ddpc console`` and ``ros2 run ddpc_experiment ddpc_console``: the console node and its web server in one
process. It listens on 127.0.0.1 unless told otherwise; another address needs ``--host`` and a token
(``--token`` or ``DDPC_CONSOLE_TOKEN``), which every request then carries (``?token=`` once, then a cookie).
``--read-only`` shows everything and commands nothing.
"""

from __future__ import annotations

import argparse
import hmac
import ipaddress
import os
import sys
import urllib.parse

from ddpc_common.dds import apply_loopback_defaults

LOOPBACK = ("127.0.0.1", "::1", "localhost")
COOKIE = "ddpc_console_token"


def parser(prog: str = "ddpc_console") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__)
    add_arguments(p)
    return p


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, default=8080, help="the web server's port (default 8080)")
    p.add_argument("--host", default="127.0.0.1", metavar="ADDR", help="listen on this address (default "
                   "127.0.0.1); any other needs --token")
    p.add_argument("--token", metavar="TOKEN", help="what a browser must bring (?token=TOKEN, then a cookie); "
                   "default: $DDPC_CONSOLE_TOKEN")
    p.add_argument("--read-only", action="store_true", help="show everything, command nothing")
    p.add_argument("--name", default="ddpc_console", help="the console's ROS node name: what the nodes' "
                   "audit trail shows as the changer (default ddpc_console)")


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_access(host: str, token: str | None) -> str:
    """Why the console may not listen on ``host`` with ``token``, or ""."""
    if is_loopback(host) or token:
        return ""
    return (f"--host {host} listens beyond this machine: give a token too (--token, or DDPC_CONSOLE_TOKEN), "
            "which every browser then brings as ?token=...")


class TokenGate:
    """ASGI middleware: with a token, every HTTP request and websocket must carry it (query ``token`` or the
    cookie it sets); anything else gets 401, a websocket is closed."""

    def __init__(self, app, token: str):
        self.app, self.token = app, token

    def _carried(self, scope) -> tuple[bool, bool]:
        """(carried, by the query string)."""
        query = urllib.parse.parse_qs(scope.get("query_string", b"").decode())
        if any(hmac.compare_digest(value, self.token) for value in query.get("token", [])):
            return True, True
        for name, value in scope.get("headers", []):
            if name == b"cookie":
                for part in value.decode().split(";"):
                    key, _, cookie = part.strip().partition("=")
                    if key == COOKIE and hmac.compare_digest(cookie, self.token):
                        return True, False
        return False, False

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        carried, by_query = self._carried(scope)
        if not carried:
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008})
                return None
            await send({"type": "http.response.start", "status": 401,
                        "headers": [(b"content-type", b"text/plain; charset=utf-8")]})
            await send({"type": "http.response.body", "body": b"ddpc console: this address needs ?token=...\n"})
            return None
        if not by_query or scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def with_cookie(message):
            if message["type"] == "http.response.start":
                message.setdefault("headers", [])
                message["headers"] = [*message["headers"], (b"set-cookie", f"{COOKIE}={self.token}; HttpOnly; "
                                                            "SameSite=Strict; Path=/".encode())]
            await send(message)

        return await self.app(scope, receive, with_cookie)


def run(args, ros_arguments: list[str] | None = None) -> int:
    """Serve the console until interrupted; 2 for an address without a token. ``ros_arguments``: a ROS
    command line for rclpy (``--ros-args -r __node:=...``)."""
    token = args.token or os.environ.get("DDPC_CONSOLE_TOKEN") or None
    refused = check_access(args.host, token)
    if refused:
        print(f"ddpc console: {refused}", file=sys.stderr)
        return 2
    apply_loopback_defaults()
    # NiceGUI serves its own test mode when it sees pytest's marker, which a console started from anything
    # running under pytest (a test, the bench's smoke run) inherits: it is not a test of NiceGUI's
    os.environ.pop("PYTEST_CURRENT_TEST", None)
    import rclpy
    from nicegui import app, ui

    from ddpc_experiment.console import pages
    from ddpc_experiment.console.ros import ConsoleNode

    rclpy.init(args=["ddpc_console", *(ros_arguments or [])])
    console = ConsoleNode(args.name)
    console.start()
    pages.build(console, args.read_only)
    if token:
        app.add_middleware(TokenGate, token=token)
    app.on_shutdown(console.stop)
    mode = "read-only" if args.read_only else "operator"
    print(f"ddpc console ({mode}, node /{args.name}): http://{args.host}:{args.port}/", flush=True)
    try:
        ui.run(host=args.host, port=args.port, reload=False, show=False, title="ddpc console",
               show_welcome_message=False, favicon="🛢", binding_refresh_interval=None)
    except KeyboardInterrupt:  # Ctrl-C, SIGINT from `ddpc run`'s or a test's stop: the normal end
        pass
    finally:
        console.stop()
        console.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    """``ros2 run ddpc_experiment ddpc_console`` (rclpy strips the ROS arguments it reads)."""
    argv = sys.argv[1:] if argv is None else argv
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    return run(parser().parse_args(argv[:split]), argv[split:])


if __name__ == "__main__":
    raise SystemExit(main())
