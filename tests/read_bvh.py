"""Reads a BVH file with an independent parser (the `bvh` package from PyPI) and prints
what it found, one `key value` per line: joints, frames, frame_time, channels, rows.

Exit codes: 0 read, 1 the file does not parse or is inconsistent, 3 the package (or
Python 3) is missing. Used by the Rust tests (tests/independent_reader.rs).
"""
import sys

try:
    from bvh import Bvh
except ImportError:
    print("the `bvh` package is not installed (python3 -m pip install bvh==0.3)", file=sys.stderr)
    sys.exit(3)


def main(path):
    with open(path) as f:
        mocap = Bvh(f.read())
    joints = mocap.get_joints_names()
    channels = sum(len(mocap.joint_channels(name)) for name in joints)
    rows = mocap.frames
    for i, row in enumerate(rows):
        if len(row) != channels:
            print(f"frame {i} has {len(row)} values, expected {channels}", file=sys.stderr)
            return 1
        for v in row:
            float(v)
    print(f"joints {len(joints)}")
    print(f"frames {mocap.nframes}")
    print(f"frame_time {mocap.frame_time!r}")
    print(f"channels {channels}")
    print(f"rows {len(rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
