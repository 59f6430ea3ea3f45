"""Write runtime/data/brdf_lut_32.npy, the split-sum LUT the lighting pass uses without an environment:
``python -m scripts.fallback_lut`` (run it when the bake's LUT changes; tests/test_pbr.py compares)."""

from __future__ import annotations

import numpy as np

from bake.ibl.lut import brdf_lut
from runtime.passes.lighting import FALLBACK_LUT

if __name__ == "__main__":
    np.save(FALLBACK_LUT, brdf_lut(32, 512))
    print(f"wrote {FALLBACK_LUT}")
