// segbox_downsweep_far: segbox_downsweep writing its output through a device address (binding 5
// holds the address and the output's length in boxes): the segment boxes of a reduction whose
// output exceeds one binding (where a chunk's segments land in it depends on the flags, so no
// binding range can be cut for them when recording).
//
// segbox_downsweep: the segmented box scan of each tile of WG*ITEMS points, continuing the segment
// open at the tile's start with carries[g] (an 8-word box). Mode BOX_SEGMENTS (level 0): the box of
// every segment, written to out[segment] (6 words) at its last element (and at the range's last
// element, where a later chunk may go on with the segment and overwrite it). Mode BOX_CARRY
// (above): out[i] = the 8-word box of the product of elements 0..i-1. Either may carry the
// BOX_CONTINUED bit.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
#extension GL_EXT_control_flow_attributes : require
#include "segbox.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Points { vec4 points[]; };
layout(std430, binding = 1) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 2) readonly buffer Carries { vec4 carries[]; };
// Inclusive scan of the flags (level 0 only): the segment of i is ids[i] - (origin != 0 ? 1 : 0),
// where origin is the flag of element 0 of the whole reduction (this range's own element 0 when
// it is not a later chunk).
layout(std430, binding = 3) readonly buffer SegmentIds { uvec4 ids[]; };
layout(std430, binding = 4) readonly buffer Origin { uint origin; };
layout(buffer_reference, std430, buffer_reference_align = 4) writeonly buffer Words { uint w[]; };
layout(std430, binding = 5) readonly buffer Target { uvec2 address; uint capacity; } target;

void store_words(uint o, vec3 v) {
    Words out_words = Words(target.address);
    out_words.w[o] = floatBitsToUint(v.x);
    out_words.w[o + 1u] = floatBitsToUint(v.y);
    out_words.w[o + 2u] = floatBitsToUint(v.z);
}

void store_segment_box(uint segment, vec3 lo, vec3 hi) {
    store_words(segment * 6u, lo);
    store_words(segment * 6u + 3u, hi);
}

void store_carry_box(uint i, vec3 lo, vec3 hi) {
    uint o = i * BOX_WORDS;
    store_words(o, lo);
    store_words(o + 4u, hi);
    Words(target.address).w[o + 3u] = 0u;
    Words(target.address).w[o + 7u] = 0u;
}

uint segment_capacity() {
    return target.capacity;
}

#include "segbox_down.glsl"

void main() {
    box_downsweep();
}
