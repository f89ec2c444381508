"""A desk off loopback: every request needs its token, a WebSocket also
an Origin of its own. tokens.py HOST PORT TOKEN; prints one JSON line of
the statuses it got."""

import base64
import http.client
import json
import os
import socket
import sys


def get(host, port, path, headers=None):
    c = http.client.HTTPConnection(host, port, timeout=10)
    c.request("GET", path, headers=headers or {})
    r = c.getresponse()
    r.read()
    c.close()
    return r.status


def upgrade(host, port, path, origin=None):
    """The status line of a WebSocket upgrade."""
    key = base64.b64encode(os.urandom(16)).decode()
    lines = [f"GET {path} HTTP/1.1", f"Host: {host}:{port}", "Upgrade: websocket", "Connection: Upgrade",
             f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13"]
    if origin:
        lines.append(f"Origin: {origin}")
    with socket.create_connection((host, port), timeout=10) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        head = s.recv(4096).decode(errors="replace")
    return int(head.split(" ")[1])


def main():
    host, port, token = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    own = f"http://{host}:{port}"
    out = {
        "page_without": get(host, port, "/"),
        "page_wrong": get(host, port, "/?token=" + "0" * 32),
        "page_with": get(host, port, f"/?token={token}"),
        "layout_bearer": get(host, port, "/api/layout", {"Authorization": f"Bearer {token}"}),
        "ws_without": upgrade(host, port, "/ws"),
        "ws_foreign_origin": upgrade(host, port, f"/ws?token={token}", "http://evil.example"),
        "ws_own_origin": upgrade(host, port, f"/ws?token={token}", own),
    }
    print(json.dumps(out))


main()
