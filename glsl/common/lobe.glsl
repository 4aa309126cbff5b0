// A glossy query location's BSDF record and its evaluation: the twin of
// crates/simppm-search/src/lobe.rs (GGX, Smith height-correlated G2; Schlick, complex and
// dielectric Fresnel). Every float operation is the twin's, in its order, under `precise`;
// divisions and square roots are spelled out (no normalize or inversesqrt), so a driver whose
// division and square root are correctly rounded gives the twin's bits.
#ifndef SIMPPM_LOBE_GLSL
#define SIMPPM_LOBE_GLSL

#define LOBE_WORDS 20u
#define LOBE_SCHLICK 1u
#define LOBE_COMPLEX 2u
#define LOBE_COAT 3u
#define LOBE_DIELECTRIC 4u
#define LOBE_PLASTIC 5u

struct Lobe {
    vec3 t;
    vec3 b;
    vec3 n;
    vec3 wo;
    float alpha;
    uint kind;
    vec3 a;
    vec3 c;
};

float lobe_dot(vec3 u, vec3 v) {
    precise float d = u.x * v.x + u.y * v.y + u.z * v.z;
    return d;
}

vec3 lobe_unit(vec3 v) {
    precise float len = sqrt(lobe_dot(v, v));
    precise float x = v.x / len;
    precise float y = v.y / len;
    precise float z = v.z / len;
    return vec3(x, y, z);
}

float lobe_ggx_d(float alpha, float hz) {
    if (hz <= 0.0) {
        return 0.0;
    }
    precise float a2 = alpha * alpha;
    precise float t = hz * hz * (a2 - 1.0) + 1.0;
    precise float d = a2 / (uintBitsToFloat(0x40490FDBu) * t * t);
    return d;
}

float lobe_lambda(float alpha, float c2) {
    precise float s2 = max(1.0 - c2, 0.0);
    precise float a2t2 = alpha * alpha * s2 / c2;
    precise float l = 0.5 * (sqrt(1.0 + a2t2) - 1.0);
    return l;
}

float lobe_ggx_g2(float alpha, float oz, float iz) {
    precise float co = oz * oz;
    precise float ci = iz * iz;
    if (co <= 0.0 || ci <= 0.0) {
        return 0.0;
    }
    precise float g = 1.0 / (1.0 + lobe_lambda(alpha, co) + lobe_lambda(alpha, ci));
    return g;
}

float lobe_fresnel_dielectric(float cos_i, float eta_i, float eta_t) {
    float c = clamp(cos_i, 0.0, 1.0);
    precise float eta = eta_i / eta_t;
    precise float sin2_t = eta * eta * max(1.0 - c * c, 0.0);
    if (sin2_t >= 1.0) {
        return 1.0;
    }
    precise float cos_t = sqrt(1.0 - sin2_t);
    precise float rs = (eta_i * c - eta_t * cos_t) / (eta_i * c + eta_t * cos_t);
    precise float rp = (eta_t * c - eta_i * cos_t) / (eta_t * c + eta_i * cos_t);
    precise float f = 0.5 * (rs * rs + rp * rp);
    return f;
}

float lobe_fresnel_complex(float cos_i, float eta, float k) {
    float c = clamp(cos_i, 0.0, 1.0);
    precise float c2 = c * c;
    precise float s2 = 1.0 - c2;
    precise float t0 = eta * eta - k * k - s2;
    precise float a2b2 = sqrt(t0 * t0 + 4.0 * eta * eta * k * k);
    precise float a = sqrt(max(0.5 * (a2b2 + t0), 0.0));
    precise float t1 = a2b2 + c2;
    precise float t2 = 2.0 * c * a;
    precise float rs = (t1 - t2) / (t1 + t2);
    precise float t3 = c2 * a2b2 + s2 * s2;
    precise float t4 = t2 * s2;
    precise float rp = rs * (t3 - t4) / (t3 + t4);
    precise float f = 0.5 * (rs + rp);
    return f;
}

// D * G2 / (4 cos_o cos_i) of the reflection half vector h (returned), both directions above.
float lobe_reflection(float alpha, vec3 wo, vec3 wi, out vec3 h) {
    precise float sx = wo.x + wi.x;
    precise float sy = wo.y + wi.y;
    precise float sz = wo.z + wi.z;
    h = lobe_unit(vec3(sx, sy, sz));
    precise float v = lobe_ggx_d(alpha, h.z) * lobe_ggx_g2(alpha, wo.z, wi.z) / (4.0 * wo.z * wi.z);
    return v;
}

// f(wo, wi) for light arriving from world direction dir: simppm_search::lobe::Lobe::eval.
vec3 lobe_eval(Lobe l, vec3 dir) {
    precise float ix = lobe_dot(dir, l.t);
    precise float iy = lobe_dot(dir, l.b);
    precise float iz = lobe_dot(dir, l.n);
    vec3 wi = vec3(ix, iy, iz);
    vec3 wo = l.wo;
    if (l.kind == LOBE_SCHLICK || l.kind == LOBE_COMPLEX || l.kind == LOBE_COAT) {
        precise float oi = wo.z * wi.z;
        if (oi <= 0.0) {
            return vec3(0.0);
        }
        float s = wo.z > 0.0 ? 1.0 : -1.0;
        precise vec3 wos = wo * s;
        precise vec3 wis = wi * s;
        vec3 h;
        precise float v = lobe_reflection(l.alpha, wos, wis, h);
        precise float oh = lobe_dot(wos, h);
        if (l.kind == LOBE_SCHLICK) {
            precise float m = 1.0 - clamp(oh, 0.0, 1.0);
            precise float m2 = m * m;
            precise float m5 = m2 * m2 * m;
            precise float fx = l.a.x + (1.0 - l.a.x) * m5;
            precise float fy = l.a.y + (1.0 - l.a.y) * m5;
            precise float fz = l.a.z + (1.0 - l.a.z) * m5;
            precise vec3 r = vec3(fx * v, fy * v, fz * v);
            return r;
        }
        if (l.kind == LOBE_COMPLEX) {
            precise float fx = lobe_fresnel_complex(oh, l.a.x, l.c.x);
            precise float fy = lobe_fresnel_complex(oh, l.a.y, l.c.y);
            precise float fz = lobe_fresnel_complex(oh, l.a.z, l.c.z);
            precise vec3 r = vec3(fx * v, fy * v, fz * v);
            return r;
        }
        precise float f = lobe_fresnel_dielectric(oh, 1.0, l.a.x) * v;
        return vec3(f);
    }
    if (l.kind == LOBE_DIELECTRIC) {
        if (wo.z == 0.0 || wi.z == 0.0) {
            return vec3(0.0);
        }
        float ior = l.a.x;
        float s = wo.z > 0.0 ? 1.0 : -1.0;
        precise vec3 wos = wo * s;
        precise vec3 wis = wi * s;
        float eta_o = s > 0.0 ? 1.0 : ior;
        float eta_i = s > 0.0 ? ior : 1.0;
        if (wis.z > 0.0) {
            vec3 h;
            precise float v = lobe_reflection(l.alpha, wos, wis, h);
            precise float f = lobe_fresnel_dielectric(lobe_dot(wos, h), eta_o, eta_i) * v;
            return vec3(f);
        }
        precise float gx = -(wos.x * eta_o + wis.x * eta_i);
        precise float gy = -(wos.y * eta_o + wis.y * eta_i);
        precise float gz = -(wos.z * eta_o + wis.z * eta_i);
        vec3 g = vec3(gx, gy, gz);
        precise float len = sqrt(lobe_dot(g, g));
        if (!(len > 0.0)) {
            return vec3(0.0);
        }
        precise float hx = gx / len;
        precise float hy = gy / len;
        precise float hz = gz / len;
        vec3 h = gz < 0.0 ? vec3(-hx, -hy, -hz) : vec3(hx, hy, hz);
        precise float oh = lobe_dot(wos, h);
        precise float ih = lobe_dot(wis, h);
        if (!(oh > 0.0 && ih < 0.0)) {
            return vec3(0.0);
        }
        precise float f = lobe_fresnel_dielectric(oh, eta_o, eta_i);
        precise float den = eta_i * ih + eta_o * oh;
        precise float num = abs(ih * oh) * eta_o * eta_o * (1.0 - f) * lobe_ggx_g2(l.alpha, wos.z, wis.z)
            * lobe_ggx_d(l.alpha, h.z);
        precise float t = num / (abs(wos.z * wis.z) * den * den);
        return vec3(t);
    }
    if (l.kind == LOBE_PLASTIC) {
        if (wo.z <= 0.0 || wi.z <= 0.0) {
            return vec3(0.0);
        }
        float ior = l.c.x;
        vec3 h;
        precise float v = lobe_reflection(l.alpha, wo, wi, h);
        precise float spec = lobe_fresnel_dielectric(lobe_dot(wo, h), 1.0, ior) * v;
        precise float diffuse = (1.0 - lobe_fresnel_dielectric(wo.z, 1.0, ior))
            * (1.0 - lobe_fresnel_dielectric(wi.z, 1.0, ior)) / uintBitsToFloat(0x40490FDBu);
        precise vec3 r = vec3(spec + l.a.x * diffuse, spec + l.a.y * diffuse, spec + l.a.z * diffuse);
        return r;
    }
    return vec3(0.0);
}

#endif
