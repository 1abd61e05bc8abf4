#!/usr/bin/env python3
"""Writes small seed inputs for the fuzz targets into fuzz/corpus/<target>/ (not kept in git).

Usage, from the repository root:  python3 fuzz/make_seeds.py
Standard library only: the bags, the MCAP file and the PNG frames are built byte by byte
(a 16x12 frame with a bright band, a few joint states), so each seed is a few hundred bytes and
the fuzzers spend their time in the readers, not in copying large fixtures.
"""

import struct
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fuzz" / "corpus"
W, H = 16, 12
STAMP_S = 1_702_396_800
JOINTS = ["joint_a1", "joint_a2", "joint_a3", "joint_a4", "joint_a5", "joint_a6"]


def seed(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def pixels():
    """Rows of an 8-bit gray frame: dark, a bright vertical band in the middle."""
    return [bytes(220 if 6 <= x < 10 else 30 for x in range(W)) for _ in range(H)]


def png(rows, depth=8):
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    ihdr = struct.pack(">IIBBBBB", W, H, depth, 0, 0, 0, 0)
    raw = b"".join(b"\x00" + r for r in rows)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


# --- ROS 1 bag (format 2.0, one uncompressed chunk) -------------------------------------------


def field(name, value):
    body = name.encode() + b"=" + value
    return struct.pack("<I", len(body)) + body


def record(fields, data):
    header = b"".join(field(k, v) for k, v in fields)
    return struct.pack("<I", len(header)) + header + struct.pack("<I", len(data)) + data


def ros1_string(s):
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def ros1_header(seq, sec, nsec):
    return struct.pack("<III", seq, sec, nsec) + ros1_string("camera")


def ros1_image(k):
    rows = b"".join(pixels())
    return (
        ros1_header(k, STAMP_S, k * 20_000_000)
        + struct.pack("<II", H, W)
        + ros1_string("mono8")
        + struct.pack("<BI", 0, W)
        + struct.pack("<I", len(rows))
        + rows
    )


def ros1_joints(k):
    doubles = lambda xs: struct.pack("<I", len(xs)) + b"".join(struct.pack("<d", x) for x in xs)
    names = struct.pack("<I", len(JOINTS)) + b"".join(ros1_string(n) for n in JOINTS)
    q = [0.1 * k, -1.5, 1.5, 0.0, 0.7, 0.0]
    return ros1_header(k, STAMP_S, k * 10_000_000) + names + doubles(q) + doubles([]) + doubles([])


def ros1_bag():
    u32, u64 = (lambda v: struct.pack("<I", v)), (lambda v: struct.pack("<Q", v))
    time = lambda sec, nsec: struct.pack("<II", sec, nsec)
    conns = [(0, "/camera/image_raw", "sensor_msgs/Image"), (1, "/joint_states", "sensor_msgs/JointState")]

    def conn_record(cid, topic, type_name):
        data = b"".join(
            field(k, v.encode())
            for k, v in [("topic", topic), ("type", type_name), ("md5sum", "*"), ("message_definition", "")]
        )
        return record([("op", b"\x07"), ("conn", u32(cid)), ("topic", topic.encode())], data)

    messages = [(0, k, ros1_image(k)) for k in range(3)] + [(1, k, ros1_joints(k)) for k in range(6)]
    chunk_data, index = b"", {0: [], 1: []}
    for cid, topic, type_name in conns:
        chunk_data += conn_record(cid, topic, type_name)
    times = []
    for cid, k, msg in messages:
        t = (STAMP_S, k * (20_000_000 if cid == 0 else 10_000_000))
        index[cid].append((t, len(chunk_data)))
        times.append(t)
        chunk_data += record([("op", b"\x02"), ("conn", u32(cid)), ("time", time(*t))], msg)
    magic = b"#ROSBAG V2.0\n"
    header_len = 4096
    chunk_pos = len(magic) + header_len
    chunk = record([("op", b"\x05"), ("compression", b"none"), ("size", u32(len(chunk_data)))], chunk_data)
    indexes = b""
    for cid in (0, 1):
        entries = b"".join(time(*t) + u32(off) for t, off in index[cid])
        indexes += record([("op", b"\x04"), ("ver", u32(1)), ("conn", u32(cid)), ("count", u32(len(index[cid])))], entries)
    index_pos = chunk_pos + len(chunk) + len(indexes)
    summary = b"".join(conn_record(*c) for c in conns)
    start, end = min(times), max(times)
    counts = b"".join(u32(cid) + u32(len(index[cid])) for cid in (0, 1))
    summary += record(
        [
            ("op", b"\x06"),
            ("ver", u32(1)),
            ("chunk_pos", u64(chunk_pos)),
            ("start_time", time(*start)),
            ("end_time", time(*end)),
            ("count", u32(2)),
        ],
        counts,
    )
    head_fields = [("op", b"\x03"), ("index_pos", u64(index_pos)), ("conn_count", u32(2)), ("chunk_count", u32(1))]
    head = b"".join(field(k, v) for k, v in head_fields)
    pad = header_len - (4 + len(head) + 4)
    bag_header = struct.pack("<I", len(head)) + head + struct.pack("<I", pad) + b" " * pad
    assert len(bag_header) == header_len
    return magic + bag_header + chunk + indexes + summary


# --- MCAP (unchunked, CDR messages, no summary) ------------------------------------------------


class Cdr:
    def __init__(self):
        self.b = bytearray()

    def align(self, n):
        while len(self.b) % n:
            self.b.append(0)

    def u32(self, v):
        self.align(4)
        self.b += struct.pack("<I", v)

    def i32(self, v):
        self.align(4)
        self.b += struct.pack("<i", v)

    def f64(self, v):
        self.align(8)
        self.b += struct.pack("<d", v)

    def u8(self, v):
        self.b.append(v)

    def string(self, s):
        self.u32(len(s) + 1)
        self.b += s.encode() + b"\x00"

    def header(self, sec, nsec):
        self.i32(sec)
        self.u32(nsec)
        self.string("camera")

    def bytes(self):
        return b"\x00\x01\x00\x00" + bytes(self.b)


def cdr_image(k):
    c = Cdr()
    c.header(STAMP_S, k * 20_000_000)
    c.u32(H)
    c.u32(W)
    c.string("mono8")
    c.u8(0)
    c.u32(W)
    rows = b"".join(pixels())
    c.u32(len(rows))
    c.b += rows
    return c.bytes()


def cdr_joints(k):
    c = Cdr()
    c.header(STAMP_S, k * 10_000_000)
    c.u32(len(JOINTS))
    for n in JOINTS:
        c.string(n)
    for xs in ([0.1 * k, -1.5, 1.5, 0.0, 0.7, 0.0], [], []):
        c.u32(len(xs))
        for x in xs:
            c.f64(x)
    return c.bytes()


def mcap():
    s = lambda v: struct.pack("<I", len(v.encode())) + v.encode()
    rec = lambda op, body: bytes([op]) + struct.pack("<Q", len(body)) + body
    out = b"\x89MCAP0\r\n" + rec(0x01, s("ros2") + s("beadscope-fuzz-seeds"))
    for sid, name in [(1, "sensor_msgs/msg/Image"), (2, "sensor_msgs/msg/JointState")]:
        out += rec(0x03, struct.pack("<H", sid) + s(name) + s("ros2msg") + struct.pack("<I", 0))
    for cid, sid, topic in [(1, 1, "/camera/image_raw"), (2, 2, "/joint_states")]:
        out += rec(0x04, struct.pack("<HH", cid, sid) + s(topic) + s("cdr") + struct.pack("<I", 0))
    for k in range(6):
        if k < 3:
            t = STAMP_S * 10**9 + k * 20_000_000
            out += rec(0x05, struct.pack("<HIQQ", 1, k, t, t) + cdr_image(k))
        t = STAMP_S * 10**9 + k * 10_000_000
        out += rec(0x05, struct.pack("<HIQQ", 2, k, t, t) + cdr_joints(k))
    out += rec(0x0F, struct.pack("<I", 0))
    out += rec(0x02, struct.pack("<QQI", 0, 0, 0))
    return out + b"\x89MCAP0\r\n"


def main():
    fixtures = ROOT / "fixtures"
    default = (ROOT / "src" / "config" / "default_config.toml").read_text()
    seed("config", "default.toml", default)
    minimal = "\n".join(l for l in default.split("\n") if not l.startswith("#"))
    seed("config", "minimal.toml", minimal.split("[gaussian]")[0])

    plain = (fixtures / "joints" / "plain_deg.csv").read_text().split("\n")
    rostopic = (fixtures / "joints" / "joint_states_rostopic.csv").read_text().split("\n")
    # The first byte picks the parameters (see fuzz/src/lib.rs, `joint_params`): 0x0b a plain
    # log in degrees of 6 joints, 0x4b the same picked by name, 0x2b with the header written
    # by the target; 0x11 radians, 0x51 by name, 0x05 no unit given.
    seed("joints_plain", "deg", "\x0b" + "\n".join(plain[:8]) + "\n")
    seed("joints_plain", "deg_named", "\x4b" + "\n".join(plain[:8]) + "\n")
    seed("joints_plain", "rows_only", "\x2b" + "\n".join(plain[1:8]) + "\n")
    seed("joints_rostopic", "rad", "\x11" + "\n".join(rostopic[:6]) + "\n")
    seed("joints_rostopic", "rad_named", "\x51" + "\n".join(rostopic[:6]) + "\n")
    seed("joints_rostopic", "rows_only", "\x31" + "\n".join(rostopic[1:6]) + "\n")
    seed("joints_rostopic", "none", "\x05" + "\n".join(rostopic[:6]) + "\n")

    seed("timestamps", "header", "file,time_s\nf0.png,0.0\nf1.png,0.02\nf2.png,0.04\n")
    seed("timestamps", "bare", "f0.png,10.5\nf1.png,10.52\n")
    seed("macrograph", "distance", "section,distance_mm,width_mm\nA,10,6.2\nB,20,6.4\nC,30,6.1\n")
    seed("macrograph", "time", "section,time_s,width_mm\nA,0.5,6.2\nB,1.5,6.4\n")
    seed("planned_path", "xy", "x_mm,y_mm\n0,0\n50,0\n100,10\n")
    seed("planned_path", "xyz", "x_mm,y_mm,z_mm\n0,0,5\n50,0,5\n100,10,5\n")
    seed(
        "observations",
        "obs",
        "t_s,v_mm_s,omega_rad_s,z_x_mm,z_y_mm,z_theta_rad\n0,5,0,0,0,0\n0.1,5,0.01,,,\n0.2,5,0.01,1.0,0.01,0.002\n",
    )
    seed("wire_angles", "angles", "time_s,wire_angle_deg\n0,10\n0.5,12\n1.0,11\n")
    seed("profile", "arc", "x_mm,y_mm\n-4,0\n-3,1.2\n-1,2.3\n0,2.5\n1,2.3\n3,1.2\n4,0\n")

    seed("ros1_bag", "tiny.bag", ros1_bag())
    seed("mcap", "tiny.mcap", mcap())
    seed("decode_pipeline", "band8.png", png(pixels()))
    seed("decode_pipeline", "band16.png", png([b"".join(bytes([v, 0]) for v in r) for r in pixels()], depth=16))


if __name__ == "__main__":
    main()
