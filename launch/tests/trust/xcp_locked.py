#!/usr/bin/env python3
"""A raw XCP-on-TCP master against a locked slave (seed and key).

    xcp_locked.py HOST PORT

Connects, prints the protection status, sends every calibration and DAQ
command the slave knows (each a well-formed packet) and prints the answer
to each, uploads GET_ID's text (reads stay open), then asks a seed for DAQ and
answers it with a wrong key, and says whether the slave still answers.
One line per fact, `name: value`; exit 0 whatever the slave said (the
test reads the lines), 2 if it could not connect.
"""

import socket
import struct
import sys

COMMANDS = {
    "DOWNLOAD": [0xF0, 8] + [0] * 8,
    "SHORT_DOWNLOAD": [0xED, 8, 0, 0, 0, 0, 0, 0] + [0] * 8,
    "CLEAR_DAQ_LIST": [0xE3, 0, 0, 0],
    "SET_DAQ_PTR": [0xE2, 0, 0, 0, 0, 0],
    "WRITE_DAQ": [0xE1, 0xFF, 8, 0, 0, 0, 0, 0],
    "SET_DAQ_LIST_MODE": [0xE0, 0x10, 0, 0, 0, 0, 1, 0],
    "START_STOP_DAQ_LIST": [0xDE, 2, 0, 0],
    "START_STOP_SYNCH": [0xDD, 1],
    "GET_DAQ_CLOCK": [0xDC],
    "GET_DAQ_PROCESSOR_INFO": [0xDA],
    "GET_DAQ_RESOLUTION_INFO": [0xD9],
    "GET_DAQ_EVENT_INFO": [0xD7, 0, 0, 0],
    "FREE_DAQ": [0xD6],
    "ALLOC_DAQ": [0xD5, 0, 1, 0],
    "ALLOC_ODT": [0xD4, 0, 0, 0, 1],
    "ALLOC_ODT_ENTRY": [0xD3, 0, 0, 0, 0, 1],
}


class Master:
    def __init__(self, host, port):
        self.s = socket.create_connection((host, port), timeout=5)
        self.ctr = 0
        self.buf = b""

    def ask(self, packet):
        """The response's bytes, or None if none came within 2 s."""
        self.ctr += 1
        self.s.sendall(struct.pack("<HH", len(packet), self.ctr & 0xFFFF) + bytes(packet))
        self.s.settimeout(2)
        try:
            while True:
                if len(self.buf) >= 4:
                    n = struct.unpack_from("<H", self.buf)[0]
                    if len(self.buf) >= 4 + n:
                        body, self.buf = self.buf[4 : 4 + n], self.buf[4 + n :]
                        if body[0] in (0xFF, 0xFE):
                            return body
                        continue  # a DTO or event: not the answer
                got = self.s.recv(4096)
                if not got:
                    return None
                self.buf += got
        except socket.timeout:
            return None


def show(b):
    if b is None:
        return "no answer"
    if b[0] == 0xFE:
        return f"ERR {b[1]:#04x}"
    return "RES " + b[1:].hex()


def main():
    host, port = sys.argv[1], int(sys.argv[2])
    try:
        m = Master(host, port)
    except OSError as e:
        print(f"connect: {e}")
        return 2
    print("CONNECT:", show(m.ask([0xFF, 0])))
    status = m.ask([0xFD])
    print("protection:", f"{status[2]:#04x}" if status and status[0] == 0xFF else show(status))
    for name, p in COMMANDS.items():
        print(f"{name}:", show(m.ask(p)))
    m.ask([0xFA, 1])  # GET_ID: its text at the MTA
    print("UPLOAD:", show(m.ask([0xF5, 4])))
    seed = m.ask([0xF8, 0, 0x04])
    print("GET_SEED:", "RES" if seed and seed[0] == 0xFF and seed[1] == 32 else show(seed))
    print("UNLOCK wrong key:", show(m.ask([0xF7, 32] + [0xAA] * 32)))
    print("after the wrong key:", show(m.ask([0xFD])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
