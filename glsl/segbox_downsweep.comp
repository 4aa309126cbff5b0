// segbox_downsweep: the segmented box scan of each tile continuing the segment open at the tile's
// start with carries[g]. Mode BOX_SEGMENTS (level 0): the box of every segment, written to
// out[segment] at its last element. Mode BOX_CARRY (above): out[i] = box of the product of elements 0..i-1.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segbox.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Points { uint points[]; };
layout(std430, binding = 1) readonly buffer Flags { uint flags[]; };
layout(std430, binding = 2) readonly buffer Carries { uint carries[]; };
// Inclusive scan of the flags (level 0 only): the segment of i is ids[i] - (flags[0] != 0 ? 1 : 0).
layout(std430, binding = 3) readonly buffer SegmentIds { uint ids[]; };
layout(std430, binding = 4) writeonly buffer Output { uint result[]; };

vec3 load3(uint s) {
    return vec3(uintBitsToFloat(points[s]), uintBitsToFloat(points[s + 1u]), uintBitsToFloat(points[s + 2u]));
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
    if (g * WG >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint t = gl_LocalInvocationID.x;
    uint i = g * WG + t;
    bool live = i < params.n;
    uint flag = 0u;
    vec3 lo = vec3(BOX_INF);
    vec3 hi = vec3(-BOX_INF);
    if (live) {
        flag = (flags[i] != 0u || i == 0u) ? 1u : 0u;
        if (params.stride != 0u) {
            lo = load3(i * params.stride);
            hi = lo;
        } else {
            lo = load3(i * 6u);
            hi = load3(i * 6u + 3u);
        }
    }
    segmented_box_tile_scan(flag, lo, hi);
    uint c = g * 6u;
    vec3 carry_lo = vec3(uintBitsToFloat(carries[c]), uintBitsToFloat(carries[c + 1u]), uintBitsToFloat(carries[c + 2u]));
    vec3 carry_hi = vec3(uintBitsToFloat(carries[c + 3u]), uintBitsToFloat(carries[c + 4u]), uintBitsToFloat(carries[c + 5u]));
    if (params.mode == BOX_SEGMENTS) {
        vec3 l = box_lo[t];
        vec3 h = box_hi[t];
        if (box_flag[t] == 0u) {
            l = min3(carry_lo, l);
            h = max3(carry_hi, h);
        }
        bool last = live && (i + 1u == params.n || flags[i + 1u] != 0u);
        if (last) {
            uint segment = ids[i] - (flags[0] != 0u ? 1u : 0u);
            store_box(segment * 6u, l, h);
        }
    } else if (live) {
        vec3 l = carry_lo;
        vec3 h = carry_hi;
        if (t > 0u) {
            l = box_lo[t - 1u];
            h = box_hi[t - 1u];
            if (box_flag[t - 1u] == 0u) {
                l = min3(carry_lo, l);
                h = max3(carry_hi, h);
            }
        }
        store_box(i * 6u, l, h);
    }
}
