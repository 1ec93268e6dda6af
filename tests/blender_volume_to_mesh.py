# Blender headless (blender -b --factory-startup --python THIS -- FILE.vdb GRID): imports
# FILE.vdb as a Volume object, meshes grid GRID with the Volume to Mesh modifier (voxel
# resolution, threshold 0: a level set's zero surface) and prints "VERTS n FACES n" and
# "GRIDS name ..." for tests/blender_interop.sh.
import sys

import bpy

path, grid = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.object.volume_import(filepath=path)
vol = bpy.context.active_object
vol.data.grids.load()
print("GRIDS", " ".join(g.name for g in vol.data.grids))
obj = bpy.data.objects.new("surface", bpy.data.meshes.new("surface"))
bpy.context.collection.objects.link(obj)
mod = obj.modifiers.new("volume_to_mesh", 'VOLUME_TO_MESH')
mod.object = vol
mod.grid_name = grid
mod.resolution_mode = 'GRID'
mod.threshold = 0.0
mod.adaptivity = 0.0
mesh = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
print("VERTS", len(mesh.vertices), "FACES", len(mesh.polygons))
