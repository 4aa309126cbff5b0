//! The multiple importance sampling weights of vertex connection and
//! merging, carried along each subpath as three running quantities
//! (Georgiev, Křivánek, Davidovič and Slusallek 2012, "Light transport
//! simulation with vertex connection and merging", and Georgiev's
//! technical report "Implementing vertex connection and merging").
//!
//! A full path of `k` vertices can be made by many techniques: the camera
//! path finding the light, a light sample at any camera vertex, a
//! connection between any pair of subpath vertices, the light path
//! reaching the camera, and a merge at a non-specular vertex (not behind a
//! diffuse one: see below). Its weight
//! under one of them is that technique's density over the sum of all of
//! theirs (powered: [`mis`]). The densities differ only in which side
//! sampled each vertex, so the sum factors into what each subpath carries:
//! at a subpath's vertex `i`,
//!
//! - `dvcm`: the reverse density of the vertex before, over the density of
//!   this subpath reaching `i` (the terms in which the other side's light
//!   sample or connection ends at `i`),
//! - `dvc`: the same sum over the connections and hits further back,
//! - `dvm`: the same sum over the merges further back,
//!
//! each updated by [`Partial::arrive`] at a hit and [`Partial::scatter`] at
//! a bounce.
//!
//! Merging is a technique of a full path at a non-specular vertex only
//! while every vertex between it and the camera is specular or glossy
//! (a rough metal or rough glass: [`super::bsdf::VertexBsdf::glossy`]): at
//! the camera path's first diffuse vertex and before it, as the photon
//! mapper gathers. A merge behind a diffuse vertex has the density of the
//! merge at that vertex (two diffuse ends of one segment are symmetric)
//! but a path tracer's variance: the camera path's one bounce must find
//! the bright spot that the merge at the first vertex sees through all the
//! light paths (measured on `scenes/spot-room`: such merges carry 5% of the
//! light and the worst pixels' error, see docs/BENCHMARKS.md). [`MergeReach`]
//! says where a camera vertex stands; a light subpath drops its merges
//! behind a diffuse vertex ([`LightPartial::close`]). Densities are in solid angle at the vertex that samples,
//! converted by the cosine at the receiving vertex and the squared
//! distance. Russian roulette is left out of every density (as pbrt-v4's
//! bidirectional path tracer does): the weights still sum to one over the
//! techniques, so the estimate is unbiased, only less well balanced where
//! roulette ends paths.

/// The power heuristic's exponent 2 applied to a density or a ratio of
/// densities.
#[inline(always)]
pub fn mis(x: f32) -> f32 {
    x * x
}

/// Which techniques a pixel's full paths use besides the camera path's
/// hits and light samples (always on): the connections of its camera
/// vertices with light vertices and the light vertices reaching it from
/// the camera's side (light tracing), and merging. Every weight of a full
/// path is taken over the techniques of its pixel's mask, so a mask per
/// pixel keeps the estimate unbiased (but for merging's own bias): with
/// neither, the pixel is path-traced (light samples and BSDF samples
/// weighed against each other).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mask {
    /// Connections and light tracing.
    pub connect: bool,
    /// Merging.
    pub merge: bool,
}

impl Mask {
    /// Every technique.
    pub const ALL: Mask = Mask {
        connect: true,
        merge: true,
    };

    /// The camera path's hits and light samples alone (path tracing).
    pub const NONE: Mask = Mask {
        connect: false,
        merge: false,
    };

    /// The four masks, each at its [`Mask::index`].
    pub const EVERY: [Mask; 4] = [
        Mask::NONE,
        Mask {
            connect: true,
            merge: false,
        },
        Mask {
            connect: false,
            merge: true,
        },
        Mask::ALL,
    ];

    /// Its position in [`Mask::EVERY`]: bit 0 connections, bit 1 merging.
    pub fn index(self) -> usize {
        usize::from(self.connect) | usize::from(self.merge) << 1
    }

    /// Whether its pixel needs the pass's light paths.
    pub fn needs_light_paths(self) -> bool {
        self.connect || self.merge
    }

    /// Its name in reports: `path`, `connect`, `merge` or `all`.
    pub fn name(self) -> &'static str {
        ["path", "connect", "merge", "all"][self.index()]
    }

    #[inline(always)]
    fn c(self) -> f32 {
        if self.connect {
            1.0
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn m(self) -> f32 {
        if self.merge {
            1.0
        } else {
            0.0
        }
    }
}

/// Where a camera vertex stands for merging (the module documentation):
/// whether a merge at it is a technique of its full paths (`here`: no
/// diffuse vertex between it and the camera), and merges on the light
/// side beyond it (`beyond`: besides, it is glossy).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MergeReach {
    /// A merge at this vertex.
    pub here: bool,
    /// Merges at the light subpath's vertices beyond this one.
    pub beyond: bool,
}

impl MergeReach {
    /// A camera path's start: its first non-specular vertex can merge.
    pub const START: MergeReach = MergeReach {
        here: true,
        beyond: true,
    };

    /// At a non-specular vertex, `glossy` or not, reached with `self`.
    #[inline]
    pub fn at(self, glossy: bool) -> Self {
        Self {
            here: self.here,
            beyond: self.here && glossy,
        }
    }

    /// The reach of the next vertex after this one.
    #[inline]
    pub fn next(self) -> Self {
        Self {
            here: self.beyond,
            beyond: self.beyond,
        }
    }

    #[inline(always)]
    fn h(self) -> f32 {
        if self.here {
            1.0
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn b(self) -> f32 {
        if self.beyond {
            1.0
        } else {
            0.0
        }
    }
}

/// The constants of one pass's weights: the merging radius against the
/// number of light paths.
#[derive(Clone, Copy, Debug)]
pub struct Factors {
    /// `mis(η)`, `η = π r² N_L`: a merge's density over a connection's.
    pub vm: f32,
    /// `mis(1/η)`.
    pub vc: f32,
    /// Light paths per pass, `N_L`.
    pub light_paths: f32,
}

impl Factors {
    /// The factors for merging radius `radius` and `light_paths` light
    /// paths.
    pub fn new(radius: f32, light_paths: usize) -> Self {
        let eta = std::f32::consts::PI * radius * radius * light_paths as f32;
        Self {
            vm: mis(eta),
            vc: mis(1.0 / eta),
            light_paths: light_paths as f32,
        }
    }
}

/// A camera subpath's running partial sums at its last vertex, over the
/// techniques of its pixel's [`Mask`] (see the module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Partial {
    /// The other side's light sample or connection ending here (light
    /// tracing at the first vertex); for a light subpath's
    /// [`LightPartial::eval`], that technique's term where the mask has it.
    pub dvcm: f32,
    /// Connections and hits further back.
    pub dvc: f32,
    /// Merges further back.
    pub dvm: f32,
}

impl Partial {
    /// A camera path's start: `N_L / p_cam` (a light path that reached the
    /// camera is one of `N_L`), nothing further back.
    pub fn camera(camera_pdf: f32, f: &Factors) -> Self {
        Self {
            dvcm: mis(f.light_paths / camera_pdf),
            dvc: 0.0,
            dvm: 0.0,
        }
    }

    /// Arrival at a vertex `distance2` (squared) from the last one where
    /// the path meets the surface at cosine `cos` to its shading normal.
    #[inline]
    pub fn arrive(&mut self, distance2: f32, cos: f32) {
        let c = mis(cos);
        self.dvcm *= mis(distance2) / c;
        self.dvc /= c;
        self.dvm /= c;
    }

    /// A non-specular bounce: the new direction at cosine `cos` drawn with
    /// density `forward`, the way back with density `reverse`; `reach`
    /// the vertex's for merging.
    #[inline]
    pub fn scatter(
        &mut self,
        cos: f32,
        forward: f32,
        reverse: f32,
        f: &Factors,
        mask: Mask,
        reach: MergeReach,
    ) {
        let g = mis(cos / forward);
        let r = mis(reverse);
        let (dvcm, dvc, dvm) = (mask.c() * self.dvcm, self.dvc, self.dvm);
        self.dvc = g * (dvc * r + dvcm + mask.m() * reach.h() * f.vm);
        self.dvm = g * (dvm * r + dvcm * f.vc + reach.h());
        self.dvcm = mis(1.0 / forward);
    }

    /// A mirror or smooth glass: no technique ends here; the densities of
    /// the two directions are the same delta and cancel.
    #[inline]
    pub fn specular(&mut self, cos: f32) {
        let c = mis(cos);
        self.dvcm = 0.0;
        self.dvc *= c;
        self.dvm *= c;
    }
}

/// A light subpath's running partial sums, by the kind of technique each
/// term stands for, since the mask that decides which count is the pixel's
/// whose camera path meets the light path (not known while it is traced):
/// `[0]` the camera path's hit and the light sample, `[1]` connections and
/// light tracing, `[2]` merges (those with no diffuse vertex between
/// them and the subpath's end; the others are never techniques).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LightPartial {
    dvcm: f32,
    /// Whether `dvcm` is a light sample's term (at the first vertex).
    sample: bool,
    dvc: [f32; 3],
    dvm: [f32; 3],
}

impl LightPartial {
    /// A light path's start: `direct` the density (with the light's
    /// choice) with which a light sample picks its start, `emission` that
    /// of emitting it (start and direction, choice included), `cos` the
    /// cosine there for a light with area (its density converts to the
    /// first hit) and 1 for the environment, `None` for a light that no
    /// camera path can find (without area or extent in direction).
    pub fn start(direct: f32, emission: f32, cos: Option<f32>, f: &Factors) -> Self {
        let dvc = cos.map_or(0.0, |c| mis(c / emission));
        Self {
            dvcm: mis(direct / emission),
            sample: true,
            dvc: [dvc, 0.0, 0.0],
            dvm: [dvc * f.vc, 0.0, 0.0],
        }
    }

    /// Arrival at a vertex `distance2` (squared) from the last one (`None`
    /// for a first segment from the environment or a directional light,
    /// whose densities need no distance) at cosine `cos`.
    #[inline]
    pub fn arrive(&mut self, distance2: Option<f32>, cos: f32) {
        if let Some(d2) = distance2 {
            self.dvcm *= mis(d2);
        }
        let c = mis(cos);
        self.dvcm /= c;
        for k in 0..3 {
            self.dvc[k] /= c;
            self.dvm[k] /= c;
        }
    }

    /// A non-specular bounce ([`Partial::scatter`]).
    #[inline]
    pub fn scatter(&mut self, cos: f32, forward: f32, reverse: f32, f: &Factors) {
        let g = mis(cos / forward);
        let r = mis(reverse);
        let k = usize::from(!self.sample);
        let mut src = [0.0f32; 3];
        src[k] = self.dvcm;
        src[2] = f.vm;
        for j in 0..3 {
            self.dvc[j] = g * (self.dvc[j] * r + src[j]);
        }
        let mut src = [0.0f32; 3];
        src[k] = self.dvcm * f.vc;
        src[2] = 1.0;
        for j in 0..3 {
            self.dvm[j] = g * (self.dvm[j] * r + src[j]);
        }
        self.dvcm = mis(1.0 / forward);
        self.sample = false;
    }

    /// Arrival at a vertex that is neither glossy nor specular (diffuse, a
    /// plastic): no merge further back is a technique of a full path
    /// through it any more (the module documentation).
    #[inline]
    pub fn close(&mut self) {
        self.dvc[2] = 0.0;
        self.dvm[2] = 0.0;
    }

    /// A mirror or smooth glass ([`Partial::specular`]).
    #[inline]
    pub fn specular(&mut self, cos: f32) {
        let c = mis(cos);
        self.dvcm = 0.0;
        self.sample = false;
        for k in 0..3 {
            self.dvc[k] *= c;
            self.dvm[k] *= c;
        }
    }

    /// The partial sums over the techniques of `mask`, met by a camera
    /// vertex whose [`MergeReach::beyond`] is `beyond` (light tracing:
    /// true).
    #[inline]
    pub fn eval(&self, mask: Mask, beyond: bool) -> Partial {
        let (c, m) = (mask.c(), if beyond { 1.0 } else { 0.0 });
        Partial {
            dvcm: if self.sample { self.dvcm } else { c * self.dvcm },
            dvc: self.dvc[0] + c * self.dvc[1] + mask.m() * m * self.dvc[2],
            dvm: self.dvm[0] + c * self.dvm[1] + m * self.dvm[2],
        }
    }
}

/// The weight of emission a camera path finds: `direct` the density of a
/// light sample picking the point (area measure; solid angle for the
/// environment), `emission` that of emitting a light path from it
/// towards the camera path.
#[inline]
pub fn hit_weight(cam: &Partial, direct: f32, emission: f32) -> f32 {
    1.0 / (1.0 + mis(direct) * cam.dvcm + mis(emission) * cam.dvc)
}

/// The weight of emission a camera path finds right after its first vertex,
/// non-specular and seen straight from the camera (`direct` as for
/// [`hit_weight`]). Such direct light (a full path of one vertex) is drawn
/// by the hit and the light sample alone, weighed against each other as
/// the path tracer weighs them, not by light tracing or a merge with a
/// light path's first hit: their densities beside a small lamp are high,
/// so the weights would hand them the light, but their noise is a
/// photon count's where a light sample has almost none (measured on
/// spot-room: a ring of noise around the lamp's pool, see
/// docs/BENCHMARKS.md), and a merge there blurs the lamp's shadows.
#[inline]
pub fn direct_hit_weight(cam: &Partial, direct: f32) -> f32 {
    1.0 / (1.0 + mis(direct) * cam.dvcm)
}

/// The weight of a light sample at a camera path's first vertex
/// (non-specular, seen straight from the camera): against the hit alone
/// ([`direct_hit_weight`]); `bsdf` the BSDF's density towards the light,
/// `direct` the light sample's (infinite for a light without area).
#[inline]
pub fn direct_light_sample_weight(bsdf: f32, direct: f32) -> f32 {
    let w_light = if direct.is_finite() {
        mis(bsdf / direct)
    } else {
        0.0
    };
    1.0 / (w_light + 1.0)
}

/// The weight of a light sample at a camera vertex: `bsdf` and `reverse`
/// the BSDF's densities towards the light and back, `direct` the light
/// sample's density in solid angle (infinite for a light without area),
/// `emission_ratio` the density of emitting a light path that reaches the
/// camera vertex over the light sample's (cosine at the vertex included),
/// `reach` the camera vertex's.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn light_sample_weight(
    cam: &Partial,
    bsdf: f32,
    reverse: f32,
    direct: f32,
    emission_ratio: f32,
    f: &Factors,
    mask: Mask,
    reach: MergeReach,
) -> f32 {
    let w_light = if direct.is_finite() {
        mis(bsdf / direct)
    } else {
        0.0
    };
    let w_camera =
        mis(emission_ratio) * (mask.m() * reach.h() * f.vm + mask.c() * cam.dvcm + cam.dvc * mis(reverse));
    1.0 / (w_light + 1.0 + w_camera)
}

/// The weight of a connection between a camera vertex (its merge reach
/// `reach`) and a light vertex (`light` its [`LightPartial::eval`] for the
/// pixel's mask and `reach.beyond`):
/// `cam_to_light` the camera vertex's BSDF density of reaching the light
/// vertex (area measure there), `light_to_cam` the converse, `cam_reverse`
/// and `light_reverse` each vertex's BSDF density back along its own
/// subpath given the connection.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn connection_weight(
    cam: &Partial,
    light: &Partial,
    cam_to_light: f32,
    light_to_cam: f32,
    cam_reverse: f32,
    light_reverse: f32,
    f: &Factors,
    mask: Mask,
    reach: MergeReach,
) -> f32 {
    let vm = mask.m() * f.vm;
    let w_light = mis(cam_to_light) * (reach.b() * vm + light.dvcm + light.dvc * mis(light_reverse));
    let w_camera = mis(light_to_cam) * (reach.h() * vm + mask.c() * cam.dvcm + cam.dvc * mis(cam_reverse));
    1.0 / (w_light + 1.0 + w_camera)
}

/// The weight of a light vertex reaching the camera (`light` its
/// [`LightPartial::eval`] for the pixel's mask, beyond `true`): `camera` the density of a
/// camera path reaching the vertex (area measure), `reverse` the vertex's
/// BSDF density back along the light path given the camera's direction.
#[inline]
pub fn camera_weight(light: &Partial, camera: f32, reverse: f32, f: &Factors, mask: Mask) -> f32 {
    let w_light = mis(camera / f.light_paths) * (mask.m() * f.vm + light.dvcm + light.dvc * mis(reverse));
    1.0 / (w_light + 1.0)
}

/// The weight of merging a light vertex (`light` its
/// [`LightPartial::eval`] for the pixel's mask and the camera vertex's
/// [`MergeReach::beyond`]) at a camera vertex that can merge:
/// `cam_forward` the camera vertex's BSDF density of the light vertex's
/// direction, `cam_reverse` the converse.
#[inline]
pub fn merge_weight(
    cam: &Partial,
    light: &Partial,
    cam_forward: f32,
    cam_reverse: f32,
    f: &Factors,
    mask: Mask,
) -> f32 {
    let w_light = light.dvcm * f.vc + light.dvm * mis(cam_forward);
    let w_camera = mask.c() * cam.dvcm * f.vc + cam.dvm * mis(cam_reverse);
    1.0 / (w_light + 1.0 + w_camera)
}

/// What a light subpath's vertices say about which techniques could have
/// drawn a full path through it, whatever their densities: a mask may
/// miss light outright (the path tracer cannot draw a point light seen
/// through glass, nor connections a caustic seen through glass), and the
/// pilot counts the light each mask misses ([`super::efficiency`]).
///
/// A full path's techniques (the camera at one end, the light at the
/// other) are the camera path's hit of a light with area or of the
/// environment, a light sample from the vertex before the light, a
/// connection across any segment whose two ends are both non-specular
/// (the camera counts as one: light tracing), and a merge at the camera
/// path's first non-specular vertex at least. So the path tracer can draw the path where the
/// light can be hit or the vertex before it is non-specular, connections
/// besides where any other segment has two non-specular ends, and
/// merging wherever any technique but a light sample or hit acts: the
/// masks that merge miss nothing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LightReach {
    /// The path tracer draws the light subpath's start: the light can be
    /// hit, or its first hit is non-specular (a light sample reaches it).
    pub path: bool,
    /// Two consecutive vertices of the light subpath are non-specular (a
    /// connection draws the segment between them).
    pub edge: bool,
    /// Whether the last vertex was non-specular.
    last: bool,
}

impl LightReach {
    /// A light subpath's start at a light that a camera path can hit (a
    /// light with area, the environment) or not (a point, spot or
    /// directional light).
    pub fn start(hittable: bool) -> Self {
        Self {
            path: hittable,
            edge: false,
            last: false,
        }
    }

    /// A non-specular vertex, the subpath's first hit or not.
    #[inline]
    pub fn diffuse(&mut self, first: bool) {
        self.path |= first;
        self.edge |= self.last;
        self.last = true;
    }

    /// A mirror or smooth glass.
    #[inline]
    pub fn specular(&mut self) {
        self.last = false;
    }

    /// Whether the path tracer (`[0]`) and connections (`[1]`) miss the
    /// full paths through this light vertex made by a connection or light
    /// tracing (`cam_edge` `None`), or by a merge with a camera vertex
    /// whose subpath has (`cam_edge` `Some(true)`) two consecutive
    /// non-specular vertices, the camera and the merge vertex included.
    #[inline]
    pub fn misses(&self, cam_edge: Option<bool>) -> [bool; 2] {
        let path = !self.path;
        let connect = match cam_edge {
            None => false,
            Some(e) => path && !self.edge && !e,
        };
        [path, connect]
    }
}
