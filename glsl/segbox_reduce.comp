// segbox_reduce: the (flag, box) monoid product of each workgroup's tile of WG*ITEMS points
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

vec3 load3(uint s) {
    return vec3(uintBitsToFloat(points[s]), uintBitsToFloat(points[s + 1u]), uintBitsToFloat(points[s + 2u]));
}

FlagBox element(uint i) {
    FlagBox e;
    e.flag = box_head(flags[i], i) ? 1u : 0u;
    if (params.stride != 0u) {
        e.lo = load3(i * params.stride);
        e.hi = e.lo;
    } else {
        e.lo = load3(i * 6u);
        e.hi = load3(i * 6u + 3u);
    }
    return e;
}

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= params.n) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint first = g * tile + gl_LocalInvocationID.x * ITEMS;
    FlagBox mine = box_identity();
    for (uint k = 0u; k < ITEMS; ++k) {
        if (first + k < params.n) {
            mine = box_combine(mine, element(first + k));
        }
    }
    FlagBox total;
    segmented_box_tile_scan(mine, total);
    if (gl_LocalInvocationID.x == 0u) {
        uint o = g * 6u;
        out_boxes[o] = floatBitsToUint(total.lo.x);
        out_boxes[o + 1u] = floatBitsToUint(total.lo.y);
        out_boxes[o + 2u] = floatBitsToUint(total.lo.z);
        out_boxes[o + 3u] = floatBitsToUint(total.hi.x);
        out_boxes[o + 4u] = floatBitsToUint(total.hi.y);
        out_boxes[o + 5u] = floatBitsToUint(total.hi.z);
        out_flags[g] = total.flag;
    }
}
