"""Unwelcome clients at an agent's TLS port, for launch/tests/it/trust.rs.

  hostile.py nocert ADDR PORT CA
      a TLS client with no certificate: prints what it got back as JSON
      ({"handshake": ..., "read": ...}); the agent must send nothing
  hostile.py flood ADDR PORT CA CERT KEY PACKETS
      PACKETS hostile packets at the port, of four kinds: random bytes on
      fresh connections; TLS without a client certificate, then garbage;
      TLS with a valid certificate, then garbage inside; half-open
      connections (a TCP connect and a truncated ClientHello, held). Prints
      the counts as JSON, then holds the half-open connections until its
      stdin closes.

Only the address the test gave (loopback) is ever contacted.
"""

import json
import os
import random
import socket
import ssl
import sys


def connect(addr, port, timeout=5.0):
    s = socket.create_connection((addr, port), timeout=timeout)
    s.settimeout(timeout)
    return s


def tls_context(ca, cert=None, key=None):
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_3
    ctx.load_verify_locations(ca)
    ctx.check_hostname = False
    if cert:
        ctx.load_cert_chain(cert, key)
    return ctx


def no_cert(addr, port, ca):
    out = {}
    s = connect(addr, port)
    try:
        t = tls_context(ca).wrap_socket(s)
        out["handshake"] = "completed (TLS 1.3 checks the client's certificate after)"
        try:
            t.sendall(b"\x00" * 64)
            data = t.recv(1)
            out["read"] = "closed without a byte" if data == b"" else f"got {len(data)} byte(s)"
        except (ssl.SSLError, OSError) as e:
            out["read"] = f"refused: {e}"
    except (ssl.SSLError, OSError) as e:
        out["handshake"] = f"refused: {e}"
        out["read"] = "nothing"
    finally:
        s.close()
    print(json.dumps(out), flush=True)


def send_all(s, packets, rng, size=(1, 512)):
    """Sends up to `packets` garbage packets; how many went (the peer may close first)."""
    sent = 0
    for _ in range(packets):
        try:
            s.sendall(rng.randbytes(rng.randint(*size)))
            sent += 1
        except (ssl.SSLError, OSError):
            break
    return sent


def flood(addr, port, ca, cert, key, packets):
    rng = random.Random(int.from_bytes(os.urandom(8), "little"))
    counts = {"random": 0, "tls_no_cert": 0, "tls_garbage_inside": 0, "half_open": 0, "connections": 0, "packets": 0}
    held = []
    # half-open: a connect and a truncated ClientHello each (one packet), held open
    for _ in range(20):
        s = connect(addr, port)
        s.sendall(b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03" + rng.randbytes(16))
        held.append(s)
        counts["half_open"] += 1
        counts["connections"] += 1
    budget = packets - counts["half_open"]
    # a refused handshake costs ~100 ms (zenoh's listener pauses after each
    # failed one), so the kinds that fail in the handshake send as much as
    # they can per connection, and TLS without a certificate (about one
    # packet per connection) is 1 % of them
    per = {"random": budget * 45 // 100, "tls_no_cert": budget // 100}
    per["tls_garbage_inside"] = budget - per["random"] - per["tls_no_cert"]
    good, bad = tls_context(ca, cert, key), tls_context(ca)
    while per["random"] > counts["random"]:
        # random bytes, many to a connection until the agent drops it
        with connect(addr, port) as s:
            counts["connections"] += 1
            n = send_all(s, min(200, per["random"] - counts["random"]), rng)
            counts["random"] += max(n, 1)
    # TLS without a certificate (refused in the handshake), then with the
    # rig's and garbage inside
    for kind, ctx, batch in (("tls_no_cert", bad, 100), ("tls_garbage_inside", good, 500)):
        while per[kind] > counts[kind]:
            with connect(addr, port) as s:
                counts["connections"] += 1
                try:
                    t = ctx.wrap_socket(s)
                    n = send_all(t, min(batch, per[kind] - counts[kind]), rng)
                except (ssl.SSLError, OSError):
                    n = 0
                counts[kind] += max(n, 1)
    counts["packets"] = sum(counts[k] for k in ("random", "tls_no_cert", "tls_garbage_inside", "half_open"))
    print(json.dumps(counts), flush=True)
    sys.stdin.read()
    for s in held:
        s.close()


def main():
    if len(sys.argv) == 5 and sys.argv[1] == "nocert":
        no_cert(sys.argv[2], int(sys.argv[3]), sys.argv[4])
    elif len(sys.argv) == 8 and sys.argv[1] == "flood":
        flood(sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5], sys.argv[6], int(sys.argv[7]))
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
