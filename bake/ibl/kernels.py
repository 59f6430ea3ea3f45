"""Compiled (numba) inner loops of the IBL bake (the specular prefilter, the LUT, the diffuse cubes): one
texel per iteration, a fixed order of operations.

Why numba and not bigger numpy arrays: the prefilter is a gather (two bilinear
lookups per sample at a data-dependent face and level), and in numpy every
step of it materialises a (texels × samples) temporary; compiled, a texel's
samples stay in registers (measured in docs/bake.md, "Specular prefilter").

Determinism: every texel is an independent loop over its samples in a fixed
order, accumulated in float64, with numba's default strict IEEE semantics (no
``fastmath``, so no reassociation and no contraction into FMAs). Texels are
split across threads (``prange``), which changes who computes a texel but not
how, so the bytes do not depend on the thread count (tests/test_ibl.py
checks 1 thread against all of them).
"""

from __future__ import annotations

import math

import os

import numpy as np
from numba import config, njit, prange

if "NUMBA_THREADING_LAYER" not in os.environ:
    # the portable pool (no TBB/OpenMP version warnings); the bytes do not depend on the layer
    config.THREADING_LAYER = "workqueue"

# cache=True: compiled once per machine into __pycache__ (a fresh machine's first bake pays ~1-2 s for it).


@njit(cache=True, parallel=True, error_model="numpy")
def prefilter_texels(flat, offsets, sizes, normals, tangents, bitangents, coef, lo, hi, w_lo, w_hi,
                     s_axis, s_sign, t_axis, t_sign, out):
    """out[i] = Σ_k w_lo[k]·L_lo(d_ik) + w_hi[k]·L_hi(d_ik), d_ik = coef[k]·(T_i, B_i, N_i), three channels.

    ``flat`` the (P·3,) float32 texel-major padded chain (CubeChain layout, transposed and
    flattened), ``lo``/``hi`` the two levels each sample reads and ``w_lo``/``w_hi`` their weights
    (zero: not read). Face selection as :func:`bake.ibl.cube.direction_to_face` (largest
    |component|, ties to x then y); the bilinear lookup is :meth:`CubeChain.bilinear_level`'s formula.
    """
    count = coef.shape[0]
    for i in prange(normals.shape[0]):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        n0, n1, n2 = normals[i, 0], normals[i, 1], normals[i, 2]
        t0, t1, t2 = tangents[i, 0], tangents[i, 1], tangents[i, 2]
        b0, b1, b2 = bitangents[i, 0], bitangents[i, 1], bitangents[i, 2]
        for k in range(count):
            c0, c1, c2 = coef[k, 0], coef[k, 1], coef[k, 2]
            d0 = c0 * t0 + c1 * b0 + c2 * n0
            d1 = c0 * t1 + c1 * b1 + c2 * n1
            d2 = c0 * t2 + c1 * b2 + c2 * n2
            axis = 0
            major = abs(d0)
            if abs(d1) > major:
                axis = 1
                major = abs(d1)
            if abs(d2) > major:
                axis = 2
                major = abs(d2)
            da = d0 if axis == 0 else (d1 if axis == 1 else d2)
            face = 2 * axis + (1 if da < 0.0 else 0)
            inv = 1.0 / major
            sa, ta = s_axis[face], t_axis[face]
            ds = d0 if sa == 0 else (d1 if sa == 1 else d2)
            dt = d0 if ta == 0 else (d1 if ta == 1 else d2)
            s = ds * (s_sign[face] * inv)
            t = dt * (t_sign[face] * inv)
            for which in range(2):
                w = w_lo[k] if which == 0 else w_hi[k]
                if w == 0.0:
                    continue
                level = lo[k] if which == 0 else hi[k]
                n = sizes[level]
                stride = n + 2
                half = 0.5 * n
                x = s * half + (half + 0.5)  # > 0, so int() is floor
                y = t * half + (half + 0.5)
                xi = min(max(int(x), 0), n)
                yi = min(max(int(y), 0), n)
                fx = min(max(x - xi, 0.0), 1.0)
                fy = min(max(y - yi, 0.0), 1.0)
                base = 3 * (offsets[level] + (face * stride + yi) * stride + xi)
                below = base + 3 * stride
                w11 = fx * fy
                w10 = fy - w11
                w01 = fx - w11
                w00 = 1.0 - fx - w10
                a0 += w * (flat[base] * w00 + flat[base + 3] * w01 + flat[below] * w10 + flat[below + 3] * w11)
                a1 += w * (flat[base + 1] * w00 + flat[base + 4] * w01 + flat[below + 1] * w10
                           + flat[below + 4] * w11)
                a2 += w * (flat[base + 2] * w00 + flat[base + 5] * w01 + flat[below + 2] * w10
                           + flat[below + 5] * w11)
        out[i, 0] = a0
        out[i, 1] = a1
        out[i, 2] = a2


@njit(cache=True, parallel=True, error_model="numpy")
def bright_texels(normals, directions, solid_angle, radiance, alpha, scale, out):
    """out[i] = scale · Σ_b R_b D(N_i·h_b) max(0, N_i·l_b) ω_b, h_b = normalize(N_i + l_b) (fixed order over b)."""
    a2 = alpha * alpha
    channels = out.shape[1]
    for i in prange(normals.shape[0]):
        acc = np.zeros(channels, dtype=np.float64)
        n0, n1, n2 = normals[i, 0], normals[i, 1], normals[i, 2]
        for b in range(directions.shape[0]):
            n_dot_l = n0 * directions[b, 0] + n1 * directions[b, 1] + n2 * directions[b, 2]
            if n_dot_l <= 0.0:
                continue
            n_dot_h2 = 0.5 * (1.0 + n_dot_l)  # (N·h)² = (1 + N·l)/2
            k = n_dot_h2 * (a2 - 1.0) + 1.0
            weight = a2 / (math.pi * k * k) * n_dot_l * solid_angle[b]
            for c in range(channels):
                acc[c] += weight * radiance[b, c]
        for c in range(channels):
            out[i, c] = acc[c] * scale



@njit(cache=True, parallel=True, error_model="numpy")
def brdf_lut_cells(r, cos_phi, sin_phi, out):
    """out[row, col] = (A, B) of :func:`bake.ibl.lut.brdf_lut_numpy`, one cell at a time.

    ``r`` = √ξ₀, ``cos_phi``/``sin_phi`` of 2πξ₁ for the Hammersley points; row ↔ roughness
    (row + 0.5)/S, α = roughness², column ↔ N·V = (col + 0.5)/S, v = (√(1 − N·V²), 0, N·V).
    Heitz 2018 visible-normal sampling, G = G₂/G₁(v) where N·L > 0, Fc = (1 − V·H)⁵.
    """
    size = out.shape[0]
    count = r.shape[0]
    for row in prange(size):
        roughness = (row + 0.5) / size
        alpha = roughness * roughness
        a2 = alpha * alpha
        for col in range(size):
            n_dot_v = (col + 0.5) / size
            vx = math.sqrt(1.0 - n_dot_v * n_dot_v)
            vz = n_dot_v
            hx, hy, hz = alpha * vx, 0.0, vz
            norm = math.sqrt(hx * hx + hy * hy + hz * hz)
            hx, hy, hz = hx / norm, hy / norm, hz / norm
            lensq = hx * hx + hy * hy
            if lensq > 0:
                inv = 1.0 / math.sqrt(lensq)
                t1x, t1y = -hy * inv, hx * inv
            else:
                t1x, t1y = 1.0, 0.0
            # t2 = vh × t1, t1 = (t1x, t1y, 0)
            t2x = -hz * t1y
            t2y = hz * t1x
            t2z = hx * t1y - hy * t1x
            s = 0.5 * (1.0 + hz)
            c2 = min(max(n_dot_v * n_dot_v, 1e-30), 1.0)
            lambda_v = 0.5 * (-1.0 + math.sqrt(1.0 + a2 * (1.0 - c2) / c2))
            sum_a = 0.0
            sum_b = 0.0
            for k in range(count):
                p1 = r[k] * cos_phi[k]
                p2 = r[k] * sin_phi[k]
                p2 = (1.0 - s) * math.sqrt(1.0 - p1 * p1) + s * p2
                p3 = math.sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2))
                nx = p1 * t1x + p2 * t2x + p3 * hx
                ny = p1 * t1y + p2 * t2y + p3 * hy
                nz = p2 * t2z + p3 * hz
                ex, ey, ez = alpha * nx, alpha * ny, max(nz, 0.0)
                en = math.sqrt(ex * ex + ey * ey + ez * ez)
                ex, ey, ez = ex / en, ey / en, ez / en
                v_dot_h = max(vx * ex + vz * ez, 0.0)
                n_dot_l = 2.0 * v_dot_h * ez - n_dot_v
                if n_dot_l > 0.0:
                    cl = min(max(n_dot_l * n_dot_l, 1e-30), 1.0)
                    lambda_l = 0.5 * (-1.0 + math.sqrt(1.0 + a2 * (1.0 - cl) / cl))
                    g = (1.0 + lambda_v) / (1.0 + lambda_v + lambda_l)
                    fc = (1.0 - v_dot_h) ** 5
                    sum_a += (1.0 - fc) * g
                    sum_b += fc * g
            out[row, col, 0] = sum_a / count
            out[row, col, 1] = sum_b / count


@njit(cache=True, parallel=True, error_model="numpy")
def zonal_convolution(normals, directions, weights, radiance, kernels, out):
    """out[k, o] = Σ_s L_s w_k(μ) μ ω_s / Σ_s w_k(μ) μ ω_s over the texels with μ = n_o·d_s > 0.

    ``normals`` (O, 3) and ``directions`` (S, 3) float64 unit vectors, ``weights`` (S,) float64 solid
    angles, ``radiance`` (S, C) float64, ``kernels`` (K, J) float64 w_k tabulated at μ = (j + 0.5)/J
    (linear between the samples, clamped outside), ``out`` (K, O, C) float64. Every output texel sums
    its sources in order, in float64, for all K kernels in one pass over them.
    """
    count, samples = kernels.shape
    channels = radiance.shape[1]
    for o in prange(normals.shape[0]):
        nx, ny, nz = normals[o, 0], normals[o, 1], normals[o, 2]
        total = np.zeros((count, channels))
        norm = np.zeros(count)
        for s in range(directions.shape[0]):
            mu = nx * directions[s, 0] + ny * directions[s, 1] + nz * directions[s, 2]
            if mu <= 0.0:
                continue
            position = min(max(mu * samples - 0.5, 0.0), samples - 1.0)
            j = min(int(position), samples - 2)
            frac = position - j
            base = mu * weights[s]
            for k in range(count):
                w = base * (kernels[k, j] + frac * (kernels[k, j + 1] - kernels[k, j]))
                norm[k] += w
                for c in range(channels):
                    total[k, c] += w * radiance[s, c]
        for k in range(count):
            for c in range(channels):
                out[k, o, c] = total[k, c] / norm[k]
