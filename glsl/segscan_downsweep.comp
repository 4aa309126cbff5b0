// segscan_downsweep: the segmented scan of each tile of WG*ITEMS elements, continuing the segment
// open at the tile's start with carry = offsets[g]. Modes (params.mode): 0 exclusive, 1 inclusive,
// 2 carry (the value of the monoid product of all earlier elements).
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segscan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Values { uint values[]; };
layout(std430, binding = 1) readonly buffer Flags { uint flags[]; };
layout(std430, binding = 2) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 3) writeonly buffer Output { uint result[]; };

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint first = g * tile + gl_LocalInvocationID.x * ITEMS;
    uint f = 0u;
    uint v = 0u;
    for (uint k = 0u; k < ITEMS; ++k) {
        uint i = first + k;
        if (i < params.n) {
            bool head = flags[i] != 0u;
            v = head ? values[i] : v + values[i];
            f |= head ? 1u : 0u;
        }
    }
    SegPrefix p = segmented_tile_scan(f, v);
    uint running = segmented_before(p, offsets[g]);
    for (uint k = 0u; k < ITEMS; ++k) {
        uint i = first + k;
        if (i < params.n) {
            uint x = values[i];
            uint before = running;
            running = flags[i] != 0u ? x : running + x;
            uint out_value = before;
            if (params.mode == SEG_INCLUSIVE) {
                out_value = running;
            } else if (params.mode == SEG_EXCLUSIVE) {
                out_value = running - x;
            }
            result[i] = out_value;
        }
    }
}
