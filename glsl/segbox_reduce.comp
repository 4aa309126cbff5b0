// segbox_reduce: the (flag, box) monoid product of each workgroup's tile of points
// (level 0: xyz at words [i*stride, i*stride+3) of the input; above: 6-word boxes and flags).
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segbox.glsl"

layout(local_size_x_id = 0) in;
// params.stride: words per input point (xyz first); 0 means 6-word boxes (levels above 0).
layout(std430, binding = 0) readonly buffer Points { uint points[]; };
layout(std430, binding = 1) readonly buffer Flags { uint flags[]; };
layout(std430, binding = 2) writeonly buffer OutBoxes { uint out_boxes[]; };
layout(std430, binding = 3) writeonly buffer OutFlags { uint out_flags[]; };

void main() {
    uint g = group_index();
    if (g * WG >= params.n) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint i = g * WG + gl_LocalInvocationID.x;
    uint flag = 0u;
    vec3 lo = vec3(BOX_INF);
    vec3 hi = vec3(-BOX_INF);
    if (i < params.n) {
        flag = (flags[i] != 0u || i == 0u) ? 1u : 0u;
        if (params.stride != 0u) {
            uint s = i * params.stride;
            lo = vec3(uintBitsToFloat(points[s]), uintBitsToFloat(points[s + 1u]), uintBitsToFloat(points[s + 2u]));
            hi = lo;
        } else {
            uint s = i * 6u;
            lo = vec3(uintBitsToFloat(points[s]), uintBitsToFloat(points[s + 1u]), uintBitsToFloat(points[s + 2u]));
            hi = vec3(uintBitsToFloat(points[s + 3u]), uintBitsToFloat(points[s + 4u]), uintBitsToFloat(points[s + 5u]));
        }
    }
    segmented_box_tile_scan(flag, lo, hi);
    if (gl_LocalInvocationID.x == WG - 1u) {
        uint o = g * 6u;
        vec3 l = box_lo[WG - 1u];
        vec3 h = box_hi[WG - 1u];
        out_boxes[o] = floatBitsToUint(l.x);
        out_boxes[o + 1u] = floatBitsToUint(l.y);
        out_boxes[o + 2u] = floatBitsToUint(l.z);
        out_boxes[o + 3u] = floatBitsToUint(h.x);
        out_boxes[o + 4u] = floatBitsToUint(h.y);
        out_boxes[o + 5u] = floatBitsToUint(h.z);
        out_flags[g] = box_flag[WG - 1u];
    }
}
