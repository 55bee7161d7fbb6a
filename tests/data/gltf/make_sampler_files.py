#!/usr/bin/env python3
"""Writes samplers.gltf / samplers.glb: a 3-joint skin under a transformed parent node with
CUBICSPLINE, STEP and normalized-integer LINEAR samplers (the shipped models are all float
LINEAR). The test (tests/unit/gltf_sampling_test.cpp) evaluates these per the glTF spec.
Run from this folder: python3 make_sampler_files.py"""
import base64, json, math, struct

blob = bytearray()
views, accessors = [], []

def add(fmt_char, comps, type_name, values, component_type, normalized=False):
    while len(blob) % 4:
        blob.append(0)
    off = len(blob)
    for v in values:
        blob.extend(struct.pack("<" + fmt_char, v))
    views.append({"buffer": 0, "byteOffset": off, "byteLength": len(blob) - off})
    acc = {"bufferView": len(views) - 1, "componentType": component_type, "count": len(values) // comps,
           "type": type_name}
    if normalized:
        acc["normalized"] = True
    if type_name == "SCALAR":
        acc["min"], acc["max"] = [min(values)], [max(values)]
    accessors.append(acc)
    return len(accessors) - 1

def f32(values, comps, type_name):
    return add("f", comps, type_name, values, 5126)

def quat_axis(ax, ay, az, deg):
    n = math.sqrt(ax * ax + ay * ay + az * az)
    h = math.radians(deg) / 2
    s = math.sin(h) / n
    return [ax * s, ay * s, az * s, math.cos(h)]

# Inverse bind matrices: identity-ish with a translation (only stored, not used by sampling).
ibm = []
for j in range(3):
    ibm += [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -float(j), 0, 1]
ibm_acc = f32(ibm, 16, "MAT4")

# --- Cubic: 4 keys, (in-tangent, value, out-tangent) per key.
t_cubic = f32([0.0, 0.5, 1.25, 2.0], 1, "SCALAR")
tr = []
for k, (v, a, b) in enumerate([((0, 0, 0), (0, 0, 0), (2, 1, 0)), ((1, 0.5, 0), (3, -1, 0), (1, 2, 0.5)),
                               ((2, 1, -1), (-1, 0, 4), (0.5, 0.5, 0.5)), ((0, 2, 0), (1, 1, 1), (0, 0, 0))]):
    tr += list(a) + list(v) + list(b)
cubic_t = f32(tr, 3, "VEC3")
rot = []
for k, deg in enumerate([0, 60, 150, 200]):
    q = quat_axis(0.3, 1, 0.2, deg)
    rot += [0.2 * k, -0.3, 0.1, 0.4] + q + [0.5, 0.1 * k, -0.2, 0.3]
cubic_r = f32(rot, 4, "VEC4")
sc = []
for k, (v, a, b) in enumerate([((1, 1, 1), (0, 0, 0), (1, 0, -1)), ((1.5, 1, 0.8), (0.5, 0.5, 0), (2, -1, 0)),
                               ((0.7, 1.2, 1), (0, 1, 0), (0, 0, 3)), ((1, 1, 2), (0.2, 0.2, 0.2), (0, 0, 0))]):
    sc += list(a) + list(v) + list(b)
cubic_s = f32(sc, 3, "VEC3")

# --- Step: first key after 0 (clamping before the first key).
t_step = f32([0.25, 0.75, 1.5], 1, "SCALAR")
step_t = f32([0, 0, 0, 1, 2, 3, -1, 0.5, 2], 3, "VEC3")
step_r = f32(quat_axis(1, 0, 0, 30) + quat_axis(0, 1, 0, 100) + quat_axis(1, 1, 1, -70), 4, "VEC4")
step_s = f32([1, 1, 1, 2, 2, 2, 0.5, 1, 1.5], 3, "VEC3")

# --- Normalized integer rotations (LINEAR): SHORT on J1, BYTE on J2; Prop translation (unbound), weights (ignored).
t_lin = f32([0.0, 0.4, 1.0, 1.6], 1, "SCALAR")
def quantize(qs, scale):
    return [int(round(c * scale)) for c in qs]
qs = quat_axis(0, 0, 1, 0) + quat_axis(0, 0, 1, 80) + quat_axis(0.5, 0, 1, 170) + quat_axis(1, 0.2, 0, 260)
short_r = add("h", 4, "VEC4", quantize(qs, 32767), 5122, normalized=True)
qb = quat_axis(0, 1, 0, 10) + quat_axis(0, 1, 0, 120) + quat_axis(1, 1, 0, 45) + quat_axis(1, 0, 0, -90)
byte_r = add("b", 4, "VEC4", quantize(qb, 127), 5120, normalized=True)
prop_t = f32([0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0], 3, "VEC3")
weights = f32([0, 1, 0.5, 0], 1, "SCALAR")

offset = quat_axis(0, 1, 0, 90)
doc = {
    "asset": {"version": "2.0", "generator": "posecast tests/data/gltf/make_sampler_files.py"},
    "scene": 0,
    "scenes": [{"nodes": [0]}],
    "nodes": [
        # Parent of the root joint: a matrix (T(1,2,3) * R(90 deg about Y) * S(2)).
        {"name": "Offset", "children": [1, 4],
         "matrix": [0, 0, -2, 0, 0, 2, 0, 0, 2, 0, 0, 0, 1, 2, 3, 1]},
        {"name": "J0", "children": [2], "translation": [0, 1, 0]},
        {"name": "J1", "children": [3], "translation": [0, 1, 0], "rotation": quat_axis(1, 0, 0, 20)},
        {"name": "J2", "translation": [0, 0.5, 0], "scale": [1, 1.5, 1]},
        {"name": "Prop", "translation": [3, 0, 0]},
    ],
    "skins": [{"name": "Skin", "joints": [1, 2, 3], "inverseBindMatrices": ibm_acc, "skeleton": 1}],
    "animations": [
        {"name": "Cubic",
         "samplers": [{"input": t_cubic, "output": o, "interpolation": "CUBICSPLINE"} for o in (cubic_t, cubic_r, cubic_s)],
         "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}},
                      {"sampler": 1, "target": {"node": 2, "path": "rotation"}},
                      {"sampler": 2, "target": {"node": 3, "path": "scale"}}]},
        {"name": "Step",
         "samplers": [{"input": t_step, "output": o, "interpolation": "STEP"} for o in (step_t, step_r, step_s)],
         "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}},
                      {"sampler": 1, "target": {"node": 2, "path": "rotation"}},
                      {"sampler": 2, "target": {"node": 3, "path": "scale"}}]},
        {"name": "NormalizedInts",
         "samplers": [{"input": t_lin, "output": short_r}, {"input": t_lin, "output": byte_r, "interpolation": "LINEAR"},
                      {"input": t_lin, "output": prop_t}, {"input": t_lin, "output": weights}],
         "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}},
                      {"sampler": 1, "target": {"node": 3, "path": "rotation"}},
                      {"sampler": 2, "target": {"node": 4, "path": "translation"}},
                      {"sampler": 3, "target": {"node": 4, "path": "weights"}}]},
    ],
    "accessors": accessors,
    "bufferViews": views,
}

while len(blob) % 4:
    blob.append(0)
gltf = dict(doc)
gltf["buffers"] = [{"byteLength": len(blob),
                    "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()}]
with open("samplers.gltf", "w") as f:
    json.dump(gltf, f, indent=1)
    f.write("\n")

glb = dict(doc)
glb["buffers"] = [{"byteLength": len(blob)}]
js = json.dumps(glb, separators=(",", ":")).encode()
while len(js) % 4:
    js += b" "
total = 12 + 8 + len(js) + 8 + len(blob)
with open("samplers.glb", "wb") as f:
    f.write(struct.pack("<III", 0x46546C67, 2, total))
    f.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
    f.write(struct.pack("<II", len(blob), 0x004E4942) + bytes(blob))
