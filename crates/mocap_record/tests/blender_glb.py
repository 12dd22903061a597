"""Independent .glb check with Blender's own glTF importer, headless:

    blender -b --factory-startup --python blender_glb.py -- FILE.glb FPS FRAME [FRAME ...]

sets the scene to FPS (so key k lands on frame k), imports the file, and prints one line
per armature bone and requested frame: `frame name x y z`, the bone's head (its joint)
in world space, converted back from Blender's Z-up to glTF's Y-up (x, z, -y), metres.

Debian's Blender 3.4 importer still uses `numpy.bool`, which Debian's numpy 1.24 no
longer has; it is restored as the builtin `bool` (what it always was) before importing.
"""

import sys

import numpy

if not hasattr(numpy, "bool"):
    numpy.bool = bool

import bpy  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:]
path, fps, frames = argv[0], int(argv[1]), [int(f) for f in argv[2:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = fps
scene.render.fps_base = 1.0
bpy.ops.import_scene.gltf(filepath=path)
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
if len(armatures) != 1:
    sys.exit(f"expected one armature, found {len(armatures)}")
arm = armatures[0]
for k in frames:
    scene.frame_set(k)
    for bone in arm.pose.bones:
        x, y, z = arm.matrix_world @ bone.head
        print(f"{k} {bone.name} {x:.9f} {z:.9f} {-y:.9f}")
sys.stdout.flush()
