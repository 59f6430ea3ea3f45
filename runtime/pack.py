"""The pack reader, as the runtime spells it (``runtime.pack.open_pack``, ``Pack``, ``PackError``).

The reader and the format's constants and structs live in
:mod:`penumbra_core.pack`, which the bake's writer and cache share; this
module re-exports its public names (specification: docs/pack-format.md).
"""

from penumbra_core.pack import (
    ALIGNMENT,
    DIGEST_SIZE,
    DTYPES,
    ENTRY,
    ENTRY_SIZE,
    FORMAT_VERSION,
    HEADER,
    HEADER_SIZE,
    INDEX_DTYPES,
    KINDS,
    MAGIC,
    MAX_EXTENT,
    MAX_NAME_BYTES,
    MAX_NDIM,
    Pack,
    PackError,
    SectionInfo,
    align,
    extent_problem,
    name_problem,
    open_pack,
    section_digest,
)

__all__ = [
    "ALIGNMENT", "DIGEST_SIZE", "DTYPES", "ENTRY", "ENTRY_SIZE", "FORMAT_VERSION", "HEADER", "HEADER_SIZE",
    "INDEX_DTYPES", "KINDS", "MAGIC", "MAX_EXTENT", "MAX_NAME_BYTES", "MAX_NDIM", "Pack", "PackError",
    "SectionInfo", "align", "extent_problem", "name_problem", "open_pack", "section_digest",
]
