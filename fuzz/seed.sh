#!/usr/bin/env bash
# Rebuilds the committed seed corpora in fuzz/seeds/<target>/ from the repository's test
# fixtures (small files only; the fuzzers' growing corpora live under ~/.cache, see
# run.sh). Needs python3 for the binary formats. Run from anywhere.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seeds="$root/fuzz/seeds"
rm -rf "$seeds"
mkdir -p "$seeds"/{text_decoder,binary_decoder,bvh,journal,raw_take,take_header,sensor_map,calibration_file,mat_trial,slimevr_server,vmc_decoder}

# BVH: every reader fixture, plus the CMU clip cut to its hierarchy and three frames.
cp "$root"/crates/mocap_core/tests/fixtures/bvh/*.bvh "$seeds/bvh/"
cp "$root"/crates/mocap_core/tests/fuzz_regressions/bvh/*.bvh "$seeds/bvh/" 2>/dev/null || true
python3 - "$root/assets/clips/cmu_131_01.bvh" "$seeds/bvh/cmu_131_01_3frames.bvh" <<'PY'
import re, sys
text = open(sys.argv[1], newline='').read()
head, motion = text.split('MOTION', 1)
lines = motion.splitlines(keepends=True)
# lines[0] is the rest of the MOTION line, then Frames:, Frame Time:, frames.
out = head + 'MOTION' + lines[0] + re.sub(r'\d+', '3', lines[1], count=1) + ''.join(lines[2:6])
open(sys.argv[2], 'w', newline='').write(out)
PY

# Wire protocols: the shared test vectors, one file per protocol (all vectors back to back).
python3 - "$root/tests/vectors/wire.txt" "$seeds" <<'PY'
import sys
streams = {'text': b'', 'binary': b''}
for n, line in enumerate(open(sys.argv[1])):
    if line.startswith('#') or '|' not in line:
        continue
    proto, _, hexbytes = [p.strip() for p in line.split('|')]
    data = bytes.fromhex(hexbytes)
    streams[proto] += data
    open(f"{sys.argv[2]}/{proto}_decoder/vector_{n}", 'wb').write(b'\x00' + data)
for proto, data in streams.items():
    # The first byte picks where the target cuts the stream in two.
    open(f"{sys.argv[2]}/{proto}_decoder/all", 'wb').write(bytes([len(data) // 2 % 256]) + data)
PY

# Journal, raw take and header: a two-bone take written the way mocap_record writes it.
python3 - "$seeds" <<'PY'
import struct, sys, zlib
seeds = sys.argv[1]
def record(tag, body):
    head = bytes([tag]) + struct.pack('<H', len(body)) + body
    return head + struct.pack('<I', zlib.crc32(head))
layout = ("fps 100\norder ZXY\ntake_start 0.5\n"
          "joint Hips 0 0.95 0 0 0.1 0\njoint Spine 0 0.1 0 0 0.1 0\n")
cal = "calibration two_pose\nsensor 0 109 Hips 0 0 0 1 0 0 0 1\nsensor 0 115 Spine 0 0.7071068 0 0.7071068 0 0 0 1\n"
journal = ("MOCAP-JOURNAL 1\nwriter seed\n" + layout + "end\n").encode()
for i in range(3):
    body = struct.pack('<I', i) + struct.pack('<3f', 0, 0.95, 0.01 * i)
    body += struct.pack('<4f', 0, 0, 0, 1) + struct.pack('<4f', 0.1, 0, 0, 0.995)
    journal += record(ord('F'), body)
open(f"{seeds}/journal/two_bones", 'wb').write(journal)
raw = ("MOCAP-RAW 1\nwriter seed\n" + layout + cal + "end\n").encode()
def sample(link, sid, t, flags, seq, dev, kind, payload):
    return record(ord('S'), struct.pack('<HBdBBIB', link, sid, t, flags, seq, dev, kind) + payload)
raw += sample(0, 109, 0.5, 3, 1, 500000, 0, struct.pack('<4f', 0, 0, 0, 1))
raw += sample(0, 115, 0.51, 0, 0, 0, 1, struct.pack('<3f3f', 0.1, 0, 0, 0, 0, 9.81)
              + bytes([0x1b]) + struct.pack('<3f', 20, 0, -40) + struct.pack('<4f', 0, 0, 0, 1))
raw += sample(0, 109, 0.52, 0, 0, 0, 2, struct.pack('<HB', 3900, 1))
cbody = struct.pack('<dBH', 0.6, 0, 1) + struct.pack('<HBB', 0, 109, 0) + struct.pack('<8f', 0, 0, 0, 1, 0, 0, 0, 1)
raw += record(ord('C'), cbody)
raw += record(ord('E'), struct.pack('<dQ', 0.52, 3))
open(f"{seeds}/raw_take/two_sensors", 'wb').write(raw)
open(f"{seeds}/take_header/journal", 'wb').write(journal[:journal.index(b'end\n') + 4])
open(f"{seeds}/take_header/raw", 'wb').write(raw[:raw.index(b'end\n') + 4])
PY

# Sensor maps: the shipped ones.
cp "$root"/assets/mocap/*.toml "$seeds/sensor_map/"
# Calibration files: the fixture written the way save_calibration writes it.
cp "$root"/crates/mocap_record/tests/fixtures/calibration.toml "$seeds/calibration_file/"

# .mat: a minimal BROAD-shaped trial (3 samples), uncompressed and zlib-compressed.
python3 - "$seeds" <<'PY'
import struct, sys, zlib
seeds = sys.argv[1]
def pad8(b):
    return b + b'\0' * (-len(b) % 8)
def element(dtype, body):
    return pad8(struct.pack('<II', dtype, len(body)) + body)
def matrix(name, rows, cols, values):
    flags = element(6, struct.pack('<II', 6, 0))            # mxDOUBLE_CLASS
    dims = element(5, struct.pack('<ii', rows, cols))
    nm = element(1, name.encode())
    data = element(9, struct.pack(f'<{len(values)}d', *values))
    return struct.pack('<II', 14, len(flags + dims + nm + data)) + flags + dims + nm + data
n = 3
variables = [
    matrix('sampling_rate', 1, 1, [286.0]),
    matrix('imu_gyr', n, 3, [0.01 * i for i in range(3 * n)]),
    matrix('imu_acc', n, 3, [0, 0, 0, 0, 0, 0, 9.81, 9.81, 9.81]),
    matrix('imu_mag', n, 3, [20, 20, 20, 0, 0, 0, -40, -40, -40]),
    matrix('opt_quat', n, 4, [1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0]),
    matrix('movement', n, 1, [0, 1, 1]),
]
header = b'MATLAB 5.0 MAT-file, fuzz seed'.ljust(116, b' ') + b'\0' * 8 + struct.pack('<H', 0x0100) + b'IM'
open(f"{seeds}/mat_trial/plain.mat", 'wb').write(header + b''.join(variables))
compressed = b''.join(struct.pack('<II', 15, len(z)) + z for z in (zlib.compress(v) for v in variables))
open(f"{seeds}/mat_trial/compressed.mat", 'wb').write(header + compressed)
PY
# SlimeVR and VMC: datagrams built from the formats in docs/PROTOCOL.md (big-endian), framed
# the way the targets cut their input (slimevr_server: a byte (length / 4) << 2 | sender,
# then the datagram padded to whole words; vmc_decoder: a length byte, then the datagram).
python3 - "$seeds" <<'PY'
import struct, sys
root = sys.argv[1]
def pkt(kind, num, body): return struct.pack('>IQ', kind, num) + body
hs = pkt(3, 0, struct.pack('>IIIIIII', 1, 2, 3, 0, 0, 0, 22) + bytes([5]) + b'0.5.0'
         + bytes([0xaa, 0xbb, 0xcc, 0x01, 0x02, 0x03]))
rot = pkt(17, 1, struct.pack('>BBffffB', 0, 1, 0.0, 0.0, 0.0, 1.0, 3))
acc = pkt(4, 2, struct.pack('>fffB', 0.1, 0.2, 9.8, 0))
bat = pkt(12, 3, struct.pack('>ff', 3.9, 0.8))
info = pkt(15, 4, struct.pack('>BBBHBBBff', 0, 1, 5, 0, 1, 0, 1, 0.0, 0.0))
def slime(sender, d):
    d = d + b'\0' * (-len(d) % 4)
    return bytes([(len(d) // 4) << 2 | sender]) + d
open(f"{root}/slimevr_server/handshake_rotation", 'wb').write(
    b''.join(slime(0, d) for d in (hs, rot, acc, bat, info)))
open(f"{root}/slimevr_server/two_trackers", 'wb').write(
    slime(1, hs) + slime(2, hs) + slime(1, rot) + slime(2, rot))
def s(x):
    b = x.encode() + b'\0'
    return b + b'\0' * (-len(b) % 4)
def msg(addr, tags, *args):
    out = s(addr) + s(',' + tags)
    for t, a in zip(tags, args):
        out += s(a) if t == 's' else struct.pack('>f' if t == 'f' else '>i', a)
    return out
def bundle(*msgs):
    return s('#bundle') + struct.pack('>Q', 1) + b''.join(struct.pack('>i', len(m)) + m for m in msgs)
def vmc(d):
    assert len(d) < 256
    return bytes([len(d)]) + d
bone = lambda name, y, qz, qw: msg('/VMC/Ext/Bone/Pos', 'sfffffff', name, 0.0, y, 0.0, 0.0, 0.0, qz, qw)
open(f"{root}/vmc_decoder/bundle", 'wb').write(vmc(bundle(
    msg('/VMC/Ext/Root/Pos', 'sfffffff', 'root', 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    bone('Hips', 0.9, 0.0, 1.0), bone('LeftUpperArm', 0.0, 0.38, 0.92))))
open(f"{root}/vmc_decoder/messages", 'wb').write(
    vmc(msg('/VMC/Ext/OK', 'i', 1)) + vmc(msg('/VMC/Ext/T', 'f', 2.0)) + vmc(bone('Head', 0.1, 0.0, 1.0)))
PY

echo "seeds in $seeds:"; for d in "$seeds"/*; do echo "  $(basename "$d"): $(ls "$d" | wc -l) files"; done

