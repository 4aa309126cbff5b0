// The records of one pass, as the host lays them out (crates/simppm-search/src/layout.rs:
// #[repr(C)] Query and Photon, 48 bytes each). std430: a vec3 takes 16-byte alignment and the
// scalar after it fills its last 4 bytes. tests/layouts.rs checks these offsets in compiled
// SPIR-V against the Rust structs.
#ifndef SIMPPM_RECORDS_GLSL
#define SIMPPM_RECORDS_GLSL

struct Query {
    vec3 position;
    uint pixel;
    vec3 normal;
    uint depth_limit; // most bounces a photon may have made (crate::accepts)
    vec3 filter_weight;
    float radius; // the query's own search radius (crate::Query::radius)
};

struct Photon {
    vec3 position;
    uint normal_oct; // surface normal, octahedral 2 x 16-bit fixed point (crate::encode_normal)
    vec3 direction;
    uint pad1;
    vec3 flux;
    uint depth; // bounces between the light and this surface
};

#endif
