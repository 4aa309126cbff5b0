// segbox_downsweep: the segmented box scan of each tile of WG*ITEMS points, continuing the segment
// open at the tile's start with carries[g]. Mode BOX_SEGMENTS (level 0): the box of every segment,
// written to out[segment] at its last element (and at the range's last element, where a later chunk
// may go on with the segment and overwrite it). Mode BOX_CARRY (above): out[i] = box of the product
// of elements 0..i-1. Either may carry the BOX_CONTINUED bit.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segbox.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Points { uint points[]; };
layout(std430, binding = 1) readonly buffer Flags { uint flags[]; };
layout(std430, binding = 2) readonly buffer Carries { uint carries[]; };
// Inclusive scan of the flags (level 0 only): the segment of i is ids[i] - (origin != 0 ? 1 : 0),
// where origin is the flag of element 0 of the whole reduction (this range's own element 0 when
// it is not a later chunk).
layout(std430, binding = 3) readonly buffer SegmentIds { uint ids[]; };
layout(std430, binding = 4) readonly buffer Origin { uint origin; };
layout(std430, binding = 5) writeonly buffer Output { uint result[]; };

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

void store_box(uint o, vec3 l, vec3 h) {
    result[o] = floatBitsToUint(l.x);
    result[o + 1u] = floatBitsToUint(l.y);
    result[o + 2u] = floatBitsToUint(l.z);
    result[o + 3u] = floatBitsToUint(h.x);
    result[o + 4u] = floatBitsToUint(h.y);
    result[o + 5u] = floatBitsToUint(h.z);
}

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= max(params.n, 1u)) {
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
    FlagBox before = segmented_box_tile_scan(mine, total);
    // The product before this invocation's first element, the tile's carry folded in:
    // (carry) . before, whose box is before's own when it holds a head.
    uint c = g * 6u;
    vec3 carry_lo = vec3(uintBitsToFloat(carries[c]), uintBitsToFloat(carries[c + 1u]), uintBitsToFloat(carries[c + 2u]));
    vec3 carry_hi = vec3(uintBitsToFloat(carries[c + 3u]), uintBitsToFloat(carries[c + 4u]), uintBitsToFloat(carries[c + 5u]));
    vec3 lo = before.flag != 0u ? before.lo : min3(carry_lo, before.lo);
    vec3 hi = before.flag != 0u ? before.hi : max3(carry_hi, before.hi);
    for (uint k = 0u; k < ITEMS; ++k) {
        uint i = first + k;
        if (i >= params.n) {
            break;
        }
        if ((params.mode & 1u) == BOX_CARRY) {
            store_box(i * 6u, lo, hi);
        }
        FlagBox e = element(i);
        lo = e.flag != 0u ? e.lo : min3(lo, e.lo);
        hi = e.flag != 0u ? e.hi : max3(hi, e.hi);
        if ((params.mode & 1u) == BOX_SEGMENTS && (i + 1u == params.n || flags[i + 1u] != 0u)) {
            uint segment = ids[i] - (origin != 0u ? 1u : 0u);
            store_box(segment * 6u, lo, hi);
        }
    }
}
