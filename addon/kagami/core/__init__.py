# bpy-free logic of the add-on: contract maths, BVH parsing, retargeting (numpy only).
