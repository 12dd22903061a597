"""Independent .glb check with pygltflib (PyPI): loads the file, decodes the accessors it
needs by hand, runs forward kinematics over the node hierarchy with the animation's key
`k` for every channel, and prints one line per node and requested frame:
`frame name x y z` (world position, metres). Exits non-zero on anything it cannot read.

Usage: python3 read_glb.py FILE.glb FRAME [FRAME ...]
"""

import struct
import sys

from pygltflib import GLTF2

SIZES = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}
FORMATS = {5126: "f", 5123: "H", 5125: "I"}


def read(gltf, blob, index):
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    n, fmt = SIZES[acc.type], FORMATS[acc.componentType]
    item = "<" + fmt * n
    stride = view.byteStride or struct.calcsize(item)
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    return [struct.unpack_from(item, blob, start + i * stride) for i in range(acc.count)]


def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def rotate(q, v):
    x, y, z, w = qmul(qmul(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def main():
    path, frames = sys.argv[1], [int(f) for f in sys.argv[2:]]
    gltf = GLTF2().load(path)
    blob = gltf.binary_blob()
    anim = gltf.animations[0]
    keys = {}
    for ch in anim.channels:
        sampler = anim.samplers[ch.sampler]
        assert sampler.interpolation == "LINEAR", sampler.interpolation
        keys[(ch.target.node, ch.target.path)] = read(gltf, blob, sampler.output)
    parent = {}
    for i, node in enumerate(gltf.nodes):
        for c in node.children or []:
            parent[c] = i
    for k in frames:
        world = {}

        def resolve(i):
            if i in world:
                return world[i]
            node = gltf.nodes[i]
            t = keys.get((i, "translation"), [None] * (k + 1))[k] or tuple(node.translation or (0, 0, 0))
            r = keys.get((i, "rotation"), [None] * (k + 1))[k] or tuple(node.rotation or (0, 0, 0, 1))
            if i in parent:
                pt, pr = resolve(parent[i])
                pos = rotate(pr, t)
                world[i] = ((pt[0] + pos[0], pt[1] + pos[1], pt[2] + pos[2]), qmul(pr, r))
            else:
                world[i] = (t, r)
            return world[i]

        for i, node in enumerate(gltf.nodes):
            if node.mesh is not None:
                continue
            (x, y, z), _ = resolve(i)
            print(f"{k} {node.name} {x:.9f} {y:.9f} {z:.9f}")


main()
