// Shared code of the segmented box reduction: the (head flag, box) monoid,
//   (fa, A) . (fb, B) = (fa | fb, fb != 0 ? B : A u B),
// with the empty box (+inf, -inf) as identity. min/max are written as explicit comparisons so
// that the CPU twin reproduces them bit for bit.
//
// Each invocation owns ITEMS consecutive points (specialization constant 1, a multiple of 4) and
// forms their product sequentially; the workgroup then scans the invocations' products: within a
// subgroup by a segmented Hillis-Steele scan over lane shuffles (log2 of the subgroup size steps,
// no barriers, any subgroup size), across subgroups through shared memory (two barriers a tile).
//
// Memory is moved in 16-byte groups (see scan.glsl): level-0 points are records of a multiple of
// 4 words, xyz first, one vec4 load each; the boxes between levels (tile products, carries) are
// 8 words, [lo.xyz, -, hi.xyz, -], two vec4 loads; flags and segment ids are read as uvec4
// groups. The segment boxes out are 6 words, [lo.xyz, hi.xyz].
#ifndef SIMPPM_SEGBOX_GLSL
#define SIMPPM_SEGBOX_GLSL

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_shuffle : require
#include "scan.glsl"

layout(constant_id = 1) const uint ITEMS = 8;

// Output modes of segbox_downsweep.
const uint BOX_SEGMENTS = 0u; // level 0: one box per segment, written at the segment's last element
const uint BOX_CARRY = 1u;    // levels above: the box part of the product of elements 0..i-1
// Mode bit of both kernels: this range is a later chunk of a reduction longer than one binding, so
// its element 0 continues the segment open at the previous chunk's end instead of starting one.
const uint BOX_CONTINUED = 2u;

// Element i's head flag: element 0 of the whole reduction always starts a segment.
bool box_head(uint flag, uint i) {
    return flag != 0u || (i == 0u && (params.mode & BOX_CONTINUED) == 0u);
}

// Words per box between levels.
const uint BOX_WORDS = 8u;

#define BOX_INF uintBitsToFloat(0x7f800000u)

float min_of(float a, float b) { return b < a ? b : a; }
float max_of(float a, float b) { return b > a ? b : a; }
vec3 min3(vec3 a, vec3 b) { return vec3(min_of(a.x, b.x), min_of(a.y, b.y), min_of(a.z, b.z)); }
vec3 max3(vec3 a, vec3 b) { return vec3(max_of(a.x, b.x), max_of(a.y, b.y), max_of(a.z, b.z)); }

struct FlagBox {
    uint flag;
    vec3 lo;
    vec3 hi;
};

FlagBox box_identity() {
    FlagBox b;
    b.flag = 0u;
    b.lo = vec3(BOX_INF);
    b.hi = vec3(-BOX_INF);
    return b;
}

// a . b
FlagBox box_combine(FlagBox a, FlagBox b) {
    FlagBox r;
    r.flag = a.flag | b.flag;
    r.lo = b.flag != 0u ? b.lo : min3(a.lo, b.lo);
    r.hi = b.flag != 0u ? b.hi : max3(a.hi, b.hi);
    return r;
}

// Element i of this level from its loaded head flag and vec4s (a: the point, or the box's low
// corner; b: the box's high corner, above level 0); the identity at or past n.
FlagBox box_element(uint i, uint flag, vec4 a, vec4 b) {
    FlagBox e = box_identity();
    if (i < params.n) {
        e.flag = box_head(flag, i) ? 1u : 0u;
        e.lo = a.xyz;
        e.hi = params.stride != 0u ? a.xyz : b.xyz;
    }
    return e;
}

FlagBox box_shuffle(FlagBox b, uint lane) {
    FlagBox r;
    r.flag = subgroupShuffle(b.flag, lane);
    r.lo = subgroupShuffle(b.lo, lane);
    r.hi = subgroupShuffle(b.hi, lane);
    return r;
}

shared uint sg_box_flag[WG + 1];
shared vec3 sg_box_lo[WG + 1];
shared vec3 sg_box_hi[WG + 1];

// The workgroup's scan of the invocations' products `mine`: returns the product of the
// invocations before this one (the identity for invocation 0); `last` receives the product of the
// whole tile. Call from uniform control flow.
FlagBox segmented_box_tile_scan(FlagBox mine, out FlagBox last) {
    uint lane = gl_SubgroupInvocationID;
    FlagBox inclusive = mine;
    for (uint d = 1u; d < gl_SubgroupSize; d <<= 1u) {
        FlagBox other = box_shuffle(inclusive, lane >= d ? lane - d : lane);
        if (lane >= d) {
            inclusive = box_combine(other, inclusive);
        }
    }
    if (lane == gl_SubgroupSize - 1u) {
        sg_box_flag[gl_SubgroupID] = inclusive.flag;
        sg_box_lo[gl_SubgroupID] = inclusive.lo;
        sg_box_hi[gl_SubgroupID] = inclusive.hi;
    }
    barrier();
    if (gl_LocalInvocationID.x == 0u) {
        // Exclusive scan of the subgroup products in place; the total after the last slot.
        FlagBox run = box_identity();
        for (uint k = 0u; k < gl_NumSubgroups; ++k) {
            FlagBox s;
            s.flag = sg_box_flag[k];
            s.lo = sg_box_lo[k];
            s.hi = sg_box_hi[k];
            sg_box_flag[k] = run.flag;
            sg_box_lo[k] = run.lo;
            sg_box_hi[k] = run.hi;
            run = box_combine(run, s);
        }
        sg_box_flag[gl_NumSubgroups] = run.flag;
        sg_box_lo[gl_NumSubgroups] = run.lo;
        sg_box_hi[gl_NumSubgroups] = run.hi;
    }
    barrier();
    FlagBox prefix;
    prefix.flag = sg_box_flag[gl_SubgroupID];
    prefix.lo = sg_box_lo[gl_SubgroupID];
    prefix.hi = sg_box_hi[gl_SubgroupID];
    last.flag = sg_box_flag[gl_NumSubgroups];
    last.lo = sg_box_lo[gl_NumSubgroups];
    last.hi = sg_box_hi[gl_NumSubgroups];
    FlagBox below = box_shuffle(inclusive, lane == 0u ? 0u : lane - 1u);
    return lane == 0u ? prefix : box_combine(prefix, below);
}

#endif
