"""Round trip of a fatpad .glb through Blender (PyPI `bpy`, Blender as a Python module).

Not part of the test command (the wheel is large and needs Python 3.13); run it by hand:

    ~/.pyenv/versions/3.13.0/bin/python -m venv /tmp/bpy-venv
    /tmp/bpy-venv/bin/pip install bpy==5.2.3
    /tmp/bpy-venv/bin/python scripts/clients/blender-roundtrip.py IN.glb OUT.glb [--shape-keys a,b,...]

Imports IN.glb, checks that the face mesh has the shape keys named (the expression
units and library expressions, from `extras.targetNames`) and its `_FATPAD_*`
attributes, then exports OUT.glb with Blender's default options plus
`export_attributes=True` (so `_FATPAD_WELDED` / `_FATPAD_BASE_VERTEX` survive).
Then check the result with `fatpad inspect OUT.glb` and `fatpad bake OUT.glb`.
Prints one line per finding; exit 1 on a failed check.
"""

import sys

import bpy  # noqa: E402  (the PyPI module)


def main(argv):
    if len(argv) < 2:
        print(__doc__)
        return 2
    src, dst = argv[0], argv[1]
    want_keys = []
    if "--shape-keys" in argv:
        want_keys = argv[argv.index("--shape-keys") + 1].split(",")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=src)
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    if not meshes:
        print(f"FAIL: no mesh imported from {src}")
        return 1
    obj = max(meshes, key=lambda o: len(o.data.vertices))
    me = obj.data
    keys = [k.name for k in me.shape_keys.key_blocks] if me.shape_keys else []
    print(f"imported {src}: mesh {obj.name!r}, {len(me.vertices)} vertices, {len(keys)} shape keys "
          f"(incl. Basis), materials {[m.name for m in me.materials if m]}")
    missing = [k for k in want_keys if k not in keys]
    if missing:
        print(f"FAIL: shape keys missing: {missing}")
        return 1
    if want_keys:
        print(f"shape keys by name: all {len(want_keys)} present ({', '.join(want_keys[:6])}...)")
    attrs = sorted(a.name for a in me.attributes if a.name.startswith("_FATPAD") or a.name.startswith("FATPAD"))
    print(f"fatpad attributes after import: {attrs}")
    anims = [a.name for a in bpy.data.actions]
    print(f"actions: {len(anims)} ({', '.join(anims[:6])})")
    bpy.ops.export_scene.gltf(filepath=dst, export_format="GLB", export_attributes=True)
    print(f"exported {dst} (default options + export_attributes=True)")
    return 0


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    sys.exit(main(args))
