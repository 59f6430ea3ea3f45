"""Mitsuba 3 cross-check of the numpy reference (tests/support/path_tracer.py).

Mitsuba's ``path`` integrator at depth 2 (camera → surface → environment, with its own
emitter sampling and MIS) and Penumbra's BRDF as a Python BSDF plugin (``penumbra``) that
calls exactly :func:`path_tracer.brdf_cos`, so the two differ only in the integrator. The
variant is ``scalar_rgb`` (the llvm variants crash on this machine). The scene is a flat
patch (normal +Z) seen by an orthographic camera along one view direction: every pixel
estimates the same L_o(v), and their mean is compared to :func:`path_tracer.render_environment`
at that (n, v). Mitsuba's environment is the analytic probe on a lat-long bitmap
(``envmap``: u = atan2(x, −z)/2π, v = acos(y)/π, row 0 at +Y); the numpy reference gets
the same function on a cube, so the two discretisations differ by well under 1 %
for rough lobes.
"""

from __future__ import annotations

import numpy as np

from tests.support import path_tracer as PT

_REGISTERED = False


def available() -> bool:
    try:
        import mitsuba  # noqa: F401
    except Exception:
        return False
    return True


def _register():
    global _REGISTERED
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    if _REGISTERED:
        return mi

    class PenumbraBSDF(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.mat = PT.Material((props["r"], props["g"], props["b"]), props["metallic"], props["roughness"])
            self.model = "v2"
            self.alpha = PT.alpha_of(self.mat.roughness)
            self.ps = PT.lobe_probability(self.mat)
            flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            self.m_components = [flags]
            self.m_flags = flags

        def _f(self, wi, wo):
            v = np.array([[wi[0], wi[1], wi[2]]])
            l = np.array([[[wo[0], wo[1], wo[2]]]])
            return PT.brdf_cos(self.model, self.mat, v, l)[0, 0]

        def _pdf(self, wi, wo):
            v = np.array([[wi[0], wi[1], wi[2]]])
            l = np.array([[[wo[0], wo[1], wo[2]]]])
            return float(PT._pdf_brdf(v, l, self.alpha, self.ps)[0, 0])

        def sample(self, ctx, si, sample1, sample2, active=True):
            wi = si.wi
            bs = mi.BSDFSample3f()
            if wi[2] <= 0:
                return bs, mi.Color3f(0.0)
            v = np.array([[wi[0], wi[1], wi[2]]])
            if sample1 < self.ps:
                h = PT.sample_vndf(v, self.alpha, np.array([[sample2[0]]]), np.array([[sample2[1]]]))[0, 0]
                wo = 2 * np.dot(v[0], h) * h - v[0]
            else:
                r = np.sqrt(sample2[0])
                phi = 2 * np.pi * sample2[1]
                wo = np.array([r * np.cos(phi), r * np.sin(phi), np.sqrt(max(0.0, 1 - sample2[0]))])
            wo = wo / np.linalg.norm(wo)
            pdf = self._pdf(wi, wo)
            if wo[2] <= 0 or pdf <= 0:
                return bs, mi.Color3f(0.0)
            bs.wo = mi.Vector3f(*wo)
            bs.pdf = pdf
            bs.eta = 1.0
            bs.sampled_type = int(mi.BSDFFlags.GlossyReflection)
            bs.sampled_component = 0
            f = self._f(wi, wo)
            return bs, mi.Color3f(*(f / pdf))

        def eval(self, ctx, si, wo, active=True):
            if si.wi[2] <= 0 or wo[2] <= 0:
                return mi.Color3f(0.0)
            return mi.Color3f(*self._f(si.wi, wo))

        def pdf(self, ctx, si, wo, active=True):
            if si.wi[2] <= 0 or wo[2] <= 0:
                return 0.0
            return self._pdf(si.wi, wo)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def to_string(self):
            return f"PenumbraBSDF[{self.mat}]"

    mi.register_bsdf("penumbra", lambda props: PenumbraBSDF(props))
    _REGISTERED = True
    return mi


def latlong_directions(width: int, height: int) -> np.ndarray:
    """(H, W, 3) directions of Mitsuba's envmap texel centres."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    phi = 2 * np.pi * u[None, :]
    theta = np.pi * v[:, None]
    return np.stack([np.sin(phi) * np.sin(theta), np.cos(theta) * np.ones_like(phi),
                     -np.cos(phi) * np.sin(theta)], -1)


def render(radiance_fn, mat: PT.Material, v, spp: int = 256, size: int = 8, width: int = 1024) -> np.ndarray:
    """Mitsuba's L_o (RGB) of a patch with normal +Z seen along unit ``v`` (towards the eye)."""
    mi = _register()
    height = width // 2
    ss = 2
    d = latlong_directions(width * ss, height * ss)
    bitmap = radiance_fn(d).reshape(height, ss, width, ss, 3).mean(axis=(1, 3)).astype(np.float32)
    v = np.asarray(v, np.float64) / np.linalg.norm(v)
    up = [0.0, 1.0, 0.0] if abs(v[1]) < 0.9 else [1.0, 0.0, 0.0]
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},
        "sensor": {"type": "orthographic",
                   "to_world": mi.ScalarTransform4f().look_at(origin=list(v * 5.0), target=[0, 0, 0], up=up)
                   @ mi.ScalarTransform4f().scale([0.05, 0.05, 1.0]),
                   "film": {"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": spp, "seed": 7}},
        "emitter": {"type": "envmap", "bitmap": mi.Bitmap(bitmap)},
        "patch": {"type": "rectangle", "bsdf": {"type": "penumbra", "r": float(mat.base_color[0]),
                                                 "g": float(mat.base_color[1]), "b": float(mat.base_color[2]),
                                                 "metallic": float(mat.metallic), "roughness": float(mat.roughness)}},
    })
    image = np.asarray(mi.render(scene), np.float64)
    return image.reshape(-1, image.shape[-1])[:, :3].mean(axis=0)
