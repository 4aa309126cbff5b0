// segscan_downsweep: the segmented scan of each tile, continuing the segment
// open at the tile's start with carry = offsets[g]. Modes (params.mode):
// 0 exclusive, 1 inclusive, 2 carry (the value of the monoid product of all earlier elements).
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segscan.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Values { uint values[]; };
layout(std430, binding = 1) readonly buffer Flags { uint flags[]; };
layout(std430, binding = 2) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 3) writeonly buffer Output { uint result[]; };

void main() {
    uint g = group_index();
    if (g * WG >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint t = gl_LocalInvocationID.x;
    uint i = g * WG + t;
    bool live = i < params.n;
    uint v = live ? values[i] : 0u;
    uint f = live ? (flags[i] != 0u ? 1u : 0u) : 0u;
    SegPrefix p = segmented_tile_scan(f, v);
    uint carry = offsets[g];
    uint inclusive = p.flag != 0u ? p.value : carry + p.value;
    // The inclusive product of the previous element (for SEG_CARRY): from the
    // lane below, or for a subgroup's first lane from the products of the
    // subgroups before it (shared memory, still valid after the scan).
    uint lane = gl_SubgroupInvocationID;
    uint below = subgroupShuffle(inclusive, lane == 0u ? 0u : lane - 1u);
    uint sid = gl_SubgroupID;
    uint first_lane_prev = sg_flag[sid] != 0u ? sg_value[sid] : carry + sg_value[sid];
    uint out_value;
    if (params.mode == SEG_INCLUSIVE) {
        out_value = inclusive;
    } else if (params.mode == SEG_EXCLUSIVE) {
        out_value = inclusive - v;
    } else if (t == 0u) {
        out_value = carry;
    } else {
        out_value = lane == 0u ? first_lane_prev : below;
    }
    if (live) {
        result[i] = out_value;
    }
}
