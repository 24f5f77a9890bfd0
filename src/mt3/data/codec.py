"""Image and array codecs for stored demos: RGB as PNG or JPEG, depth as 16-bit PNG in mm, mask as 1-bit PNG.

Every encoder returns `bytes`; every decoder returns a fresh numpy array. Decoders raise
`StoreError` when the bytes are not a valid image, so a corrupted row gives a clear error.
"""
from __future__ import annotations

import io

import numpy as np
from PIL import Image, UnidentifiedImageError

from mt3.errors import StoreError

RGB_FORMATS = ("png", "jpeg")
MAX_DEPTH_M = 65.535  # largest depth a uint16 millimetre image can hold
_PNG_LEVEL = 3  # zlib level: ~2x faster than the default 6 for ~30% more bytes on depth


def encode_rgb(rgb: np.ndarray, fmt: str = "jpeg", quality: int = 90) -> bytes:
    """Encode (H, W, 3) uint8 RGB as "png" (lossless) or "jpeg" (lossy, `quality` 1..100)."""
    if fmt not in RGB_FORMATS:
        raise StoreError(f"unknown RGB format {fmt!r}; use one of {RGB_FORMATS}")
    buf = io.BytesIO()
    image = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), mode="RGB")
    if fmt == "png":
        image.save(buf, format="PNG", compress_level=_PNG_LEVEL)
    else:
        image.save(buf, format="JPEG", quality=int(quality), subsampling=0 if quality >= 95 else 2)
    return buf.getvalue()


def decode_rgb(data: bytes) -> np.ndarray:
    """Decode PNG or JPEG bytes to (H, W, 3) uint8 RGB."""
    return np.array(_open(data, "rgb").convert("RGB"), dtype=np.uint8)


def encode_depth(depth: np.ndarray) -> bytes:
    """Encode (H, W) depth in metres (0 = invalid) as a 16-bit PNG of whole millimetres (error <= 0.5 mm)."""
    depth = np.asarray(depth, dtype=np.float64)
    if not np.all(np.isfinite(depth)) or depth.min(initial=0.0) < 0:
        raise StoreError("depth must be finite and >= 0 metres to encode; set invalid pixels to 0")
    if depth.max(initial=0.0) > MAX_DEPTH_M:
        raise StoreError(f"depth max {depth.max():.3f} m exceeds {MAX_DEPTH_M} m, the 16-bit millimetre limit; "
                         "set pixels beyond the sensor range to 0")
    mm = np.rint(depth * 1000.0).astype(np.uint16)
    buf = io.BytesIO()
    Image.fromarray(mm).save(buf, format="PNG", compress_level=_PNG_LEVEL)
    return buf.getvalue()


def decode_depth(data: bytes) -> np.ndarray:
    """Decode a 16-bit millimetre PNG to (H, W) float32 metres."""
    mm = np.array(_open(data, "depth"))
    if mm.ndim != 2:
        raise StoreError(f"depth image decoded to shape {mm.shape}, expected (H, W)")
    return (mm.astype(np.float32) / np.float32(1000.0)).astype(np.float32)


def encode_mask(mask: np.ndarray) -> bytes:
    """Encode an (H, W) bool mask as a 1-bit PNG (lossless)."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(mask, dtype=bool)).save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def decode_mask(data: bytes) -> np.ndarray:
    """Decode a mask PNG to (H, W) bool."""
    return np.array(_open(data, "mask").convert("1"), dtype=bool)


def encode_array(arr: np.ndarray, dtype: str) -> bytes:
    """Raw little-endian bytes of `arr` cast to `dtype` ("<f4" or "<f8"); the shape is stored separately."""
    return np.ascontiguousarray(arr, dtype=np.dtype(dtype)).tobytes()


def decode_array(data: bytes, dtype: str, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Inverse of `encode_array`; raises StoreError when the byte count does not match `shape`."""
    dt = np.dtype(dtype)
    expected = int(np.prod(shape)) * dt.itemsize
    if data is None or len(data) != expected:
        got = None if data is None else len(data)
        raise StoreError(f"stored {name} has {got} bytes, expected {expected} for shape {shape}; the row is corrupted")
    return np.frombuffer(data, dtype=dt).reshape(shape).astype(dt.newbyteorder("="), copy=True)


def _open(data: bytes, what: str) -> Image.Image:
    try:
        image = Image.open(io.BytesIO(data))
        image.load()
    except (UnidentifiedImageError, OSError, TypeError, ValueError) as exc:
        raise StoreError(f"stored {what} image cannot be decoded ({exc}); the row is corrupted") from exc
    return image
