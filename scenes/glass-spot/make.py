#!/usr/bin/env python3
"""Writes glass-spot.gltf and glass-spot.bin: a glass sphere on a grey floor
under a spot light (KHR_lights_punctual), with a perspective camera, laid out
the way exporters write glTF (an external buffer, node transforms, one
material per primitive). The TOML beside it adds a sky (an [environment])."""
import json, math, struct, os

here = os.path.dirname(os.path.abspath(__file__))
bin_ = bytearray()
views, accessors = [], []

def add(data, fmt, count, type_, ctype, target, minmax=None):
    while len(bin_) % 4:
        bin_.append(0)
    off = len(bin_)
    for v in data:
        bin_.extend(struct.pack(fmt, *v) if isinstance(v, tuple) else struct.pack(fmt, v))
    views.append({"buffer": 0, "byteOffset": off, "byteLength": len(bin_) - off, "target": target})
    acc = {"bufferView": len(views) - 1, "componentType": ctype, "count": count, "type": type_}
    if minmax:
        acc["min"], acc["max"] = minmax
    accessors.append(acc)
    return len(accessors) - 1

# Unit UV sphere (radius 1): positions = normals.
rings, segs = 24, 48
pos, idx = [], []
for i in range(rings + 1):
    th = math.pi * i / rings
    for j in range(segs + 1):
        ph = 2 * math.pi * j / segs
        pos.append((math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)))
for i in range(rings):
    for j in range(segs):
        a, b = i * (segs + 1) + j, (i + 1) * (segs + 1) + j
        # Counter-clockwise seen from outside; none of zero area at the poles.
        if i > 0:
            idx += [a, a + 1, b]
        if i < rings - 1:
            idx += [b, a + 1, b + 1]
sp = add(pos, "<fff", len(pos), "VEC3", 5126, 34962, ([-1, -1, -1], [1, 1, 1]))
sn = add(pos, "<fff", len(pos), "VEC3", 5126, 34962)
si = add(idx, "<H", len(idx), "SCALAR", 5123, 34963)
# Unit floor quad [-1, 1]² facing +y.
fp = add([(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)], "<fff", 4, "VEC3", 5126, 34962, ([-1, 0, -1], [1, 0, 1]))
fi = add([0, 1, 2, 0, 2, 3], "<H", 6, "SCALAR", 5123, 34963)

def look_at_quat(eye, target):
    """Rotation taking -z to the direction eye -> target, keeping +y up."""
    f = [t - e for t, e in zip(target, eye)]
    n = math.sqrt(sum(c * c for c in f)); f = [c / n for c in f]
    up = [0, 1, 0]
    r = [f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]]
    n = math.sqrt(sum(c * c for c in r)); r = [c / n for c in r]
    u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]]
    # Columns: x = r, y = u, z = -f.
    m = [[r[0], u[0], -f[0]], [r[1], u[1], -f[1]], [r[2], u[2], -f[2]]]
    t = m[0][0] + m[1][1] + m[2][2]
    w = math.sqrt(max(0, 1 + t)) / 2
    x = (m[2][1] - m[1][2]) / (4 * w)
    y = (m[0][2] - m[2][0]) / (4 * w)
    z = (m[1][0] - m[0][1]) / (4 * w)
    return [x, y, z, w]

eye, target = [0.0, 1.6, 4.2], [0.0, 0.45, 0.0]
lamp, lamp_target = [1.2, 3.0, 0.6], [-0.25, 0.0, -0.1]
gltf = {
    "asset": {"version": "2.0", "generator": "simppm scenes/glass-spot/make.py"},
    "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_transmission", "KHR_materials_ior"],
    "extensions": {"KHR_lights_punctual": {"lights": [
        {"name": "spot", "type": "spot", "color": [1.0, 0.92, 0.8], "intensity": 150.0,
         "spot": {"innerConeAngle": math.radians(8), "outerConeAngle": math.radians(16)}}]}},
    "scene": 0,
    "scenes": [{"nodes": [0, 1, 2, 3]}],
    "nodes": [
        {"name": "floor", "mesh": 1, "scale": [3.0, 1.0, 3.0]},
        {"name": "ball", "mesh": 0, "translation": [0.0, 0.55, 0.0], "scale": [0.55, 0.55, 0.55]},
        {"name": "lamp", "translation": lamp, "rotation": look_at_quat(lamp, lamp_target),
         "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"name": "camera", "camera": 0, "translation": eye, "rotation": look_at_quat(eye, target)},
    ],
    "cameras": [{"type": "perspective", "perspective": {"yfov": math.radians(36), "aspectRatio": 1.5, "znear": 0.05}}],
    "meshes": [
        {"name": "sphere", "primitives": [{"attributes": {"POSITION": sp, "NORMAL": sn}, "indices": si, "material": 0}]},
        {"name": "quad", "primitives": [{"attributes": {"POSITION": fp}, "indices": fi, "material": 1}]},
    ],
    "materials": [
        {"name": "glass", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0, "roughnessFactor": 0},
         "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_ior": {"ior": 1.5}}},
        {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.58, 0.55, 1], "metallicFactor": 0, "roughnessFactor": 1}},
    ],
    "accessors": accessors,
    "bufferViews": views,
    "buffers": [{"uri": "glass-spot.bin", "byteLength": len(bin_)}],
}
with open(os.path.join(here, "glass-spot.bin"), "wb") as f:
    f.write(bin_)
with open(os.path.join(here, "glass-spot.gltf"), "w") as f:
    json.dump(gltf, f, indent=1)
