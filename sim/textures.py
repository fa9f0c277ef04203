"""Procedural textures: seeded, tileable images written as PNGs to a cache directory.

A texture is named ``procedural:<kind>:<seed>`` in a scene file. The kind fixes the
pattern and the palette its colours are drawn from; the seed picks the colours and the
details. Every image tiles seamlessly and covers :data:`TEXTURE_REPEAT_M` of surface,
the repeat of PyBullet's textured ground plane.

Images are cached under ``$CF_NAV_CACHE/textures`` (default ``~/.cache/cf-nav/textures``),
never in the repository, with names made from the kind and seed, so the same spec always
gives the same file.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flight.atomic_write import atomic_write
from flight.cache import cache_root

PROCEDURAL_PREFIX = "procedural:"
TEXTURE_REPEAT_M = 2.0
"""Surface size one texture image covers, metres (PyBullet's ground plane repeats every 2 m)."""
SIZE_PX = 256
_FORMAT_VERSION = 1
"""Part of every cached file name: bump it when a pattern changes."""

Rgb = tuple[int, int, int]
Image = np.ndarray


@dataclass(frozen=True)
class TextureKind:
    """A procedural pattern and the palette its colours come from."""

    palette: tuple[Rgb, ...]
    draw: Callable[[np.random.Generator, tuple[Rgb, ...]], Image]


def _grid(cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates scaled so that ``cells`` cells span the image: (rows, cols)."""
    coords = (np.arange(SIZE_PX) + 0.5) * cells / SIZE_PX
    return np.meshgrid(coords, coords, indexing="ij")


def _periodic_noise(rng: np.random.Generator, max_frequency: int) -> np.ndarray:
    """Smooth noise in [0, 1] that tiles: random Fourier modes up to ``max_frequency``."""
    spectrum = np.zeros((SIZE_PX, SIZE_PX), dtype=complex)
    freqs = np.fft.fftfreq(SIZE_PX, 1.0 / SIZE_PX)
    fy, fx = np.meshgrid(freqs, freqs, indexing="ij")
    radius = np.hypot(fx, fy)
    band = (radius > 0) & (radius <= max_frequency)
    count = int(band.sum())
    spectrum[band] = (rng.normal(size=count) + 1j * rng.normal(size=count)) / radius[band]
    field = np.real(np.fft.ifft2(spectrum))
    return (field - field.min()) / (np.ptp(field) + 1e-12)


def _pick(rng: np.random.Generator, palette: tuple[Rgb, ...], count: int) -> np.ndarray:
    """``count`` distinct palette colours as float RGB rows."""
    chosen = rng.choice(len(palette), size=count, replace=False)
    return np.array([palette[i] for i in chosen], dtype=float)


def _blend(weight: np.ndarray, a: np.ndarray, b: np.ndarray) -> Image:
    return weight[..., None] * a + (1.0 - weight[..., None]) * b


def _checker(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    a, b = _pick(rng, palette, 2)
    rows, cols = _grid(int(rng.choice([4, 8])))
    squares = ((np.floor(rows) + np.floor(cols)) % 2).astype(float)
    return _blend(squares, a, b) * (0.94 + 0.06 * _periodic_noise(rng, 24))[..., None]


def _wood(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    dark, light = _pick(rng, palette, 2)
    planks = int(rng.choice([8, 10, 16]))
    rows, _ = _grid(planks)
    plank = np.floor(rows).astype(int)
    shade = rng.uniform(0.8, 1.0, size=planks)[plank]
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * (rows * 3 + 2.0 * _periodic_noise(rng, 6)))
    seam = (rows % 1.0) < 0.06
    image = _blend(grain, dark, light) * shade[..., None]
    image[seam] *= 0.55
    return image


def _tiles(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    tile, grout = _pick(rng, palette, 2)
    cells = int(rng.choice([4, 8]))
    rows, cols = _grid(cells)
    jitter = rng.uniform(0.88, 1.0, size=(cells, cells))
    image = tile * jitter[np.floor(rows).astype(int), np.floor(cols).astype(int)][..., None]
    joint = ((rows % 1.0) < 0.05) | ((cols % 1.0) < 0.05)
    image[joint] = grout
    return image


def _noise(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    a, b = _pick(rng, palette, 2)
    return _blend(_periodic_noise(rng, int(rng.integers(4, 12))), a, b)


def _bricks(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    brick, mortar = _pick(rng, palette, 2)
    courses = int(rng.choice([16, 24]))
    rows, cols = _grid(courses)
    course = np.floor(rows).astype(int)
    along = cols / 2 + 0.5 * (course % 2)
    shade = rng.uniform(0.75, 1.0, size=(courses, courses))
    image = brick * shade[course, np.floor(along).astype(int) % (courses // 2)][..., None]
    joint = ((rows % 1.0) < 0.12) | ((along % 1.0) < 0.06)
    image[joint] = mortar
    return image


def _dots(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    dot, ground = _pick(rng, palette, 2)
    rows, cols = _grid(int(rng.choice([6, 8, 12])))
    offset_rows = rows + 0.5 * (np.floor(cols) % 2)
    distance = np.hypot(offset_rows % 1.0 - 0.5, cols % 1.0 - 0.5)
    return _blend((distance < rng.uniform(0.2, 0.35)).astype(float), dot, ground)


def _waves(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    a, b = _pick(rng, palette, 2)
    rows, cols = _grid(1)
    bands, wiggles = int(rng.integers(5, 10)), int(rng.integers(1, 4))
    phase = bands * rows + rng.uniform(0.3, 0.8) * np.sin(2 * np.pi * wiggles * cols)
    return _blend(0.5 + 0.5 * np.sin(2 * np.pi * phase), a, b)


def _stripes(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    a, b = _pick(rng, palette, 2)
    rows, cols = _grid(1)
    across, along = (int(n) for n in rng.choice([0, 1, 2], 2, replace=False))
    bands = int(rng.choice([6, 10, 16]))
    phase = bands * (across * rows + along * cols)
    return _blend(((phase % 1.0) < rng.uniform(0.3, 0.7)).astype(float), a, b)


def _mosaic(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    """Irregular cells of random shades (a periodic Voronoi diagram)."""
    a, b = _pick(rng, palette, 2)
    rows, cols = _grid(1)
    count = int(rng.integers(12, 40))
    seeds = rng.uniform(0.0, 1.0, (count, 2))
    nearest = np.full(rows.shape, np.inf)
    cell = np.zeros(rows.shape, dtype=int)
    for i, (sy, sx) in enumerate(seeds):
        dy = np.abs(rows - sy)
        dx = np.abs(cols - sx)
        distance = np.hypot(np.minimum(dy, 1 - dy), np.minimum(dx, 1 - dx))
        closer = distance < nearest
        nearest[closer], cell[closer] = distance[closer], i
    return _blend(rng.uniform(0.0, 1.0, count)[cell], a, b)


def _speckle(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    """Granite-like grains over a soft tone."""
    a, b, c = _pick(rng, palette, 3)
    tone = _blend(_periodic_noise(rng, 3), a, b)
    grains = _periodic_noise(rng, 96) > rng.uniform(0.6, 0.75)
    tone[grains] = c
    return tone


def _plaid(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    """Crossing bands of two widths, laid over each other."""
    a, b = _pick(rng, palette, 2)
    rows, cols = _grid(int(rng.choice([3, 4, 6])))
    width = rng.uniform(0.2, 0.45)
    weight = 0.5 * ((rows % 1.0) < width) + 0.5 * ((cols % 1.0) < width)
    return _blend(weight, a, b)


def _concrete(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    """Cast concrete: mottled grey in formwork panels with dark joints and tie holes."""
    a, b = _pick(rng, palette, 2)
    image = _blend(_periodic_noise(rng, int(rng.integers(3, 7))), a, b)
    image *= (0.88 + 0.12 * _periodic_noise(rng, 64))[..., None]
    rows, cols = _grid(int(rng.choice([1, 2])))
    joint = ((rows % 1.0) < 0.012) | ((cols % 1.0) < 0.012)
    holes = int(rng.choice([2, 3]))
    hole_rows, hole_cols = (rows * holes) % 1.0 - 0.5, (cols * holes) % 1.0 - 0.5
    tie = np.hypot(hole_rows, hole_cols) < 0.02 * holes
    image[joint] *= 0.7
    image[tie] *= 0.45
    return image


def _carpet(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    """Loop-pile carpet: a repeating diamond motif under fine fibres."""
    ground, motif = _pick(rng, palette, 2)
    rows, cols = _grid(int(rng.choice([4, 8, 16])))
    diamond = np.abs(rows % 1.0 - 0.5) + np.abs(cols % 1.0 - 0.5)
    weight = (diamond < rng.uniform(0.2, 0.4)).astype(float)
    fibres = 0.75 + 0.25 * _periodic_noise(rng, 128)
    return _blend(weight, motif, ground) * fibres[..., None]


def _plaster(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    """Hand-trowelled plaster: soft clouds of two tones crossed by faint strokes."""
    a, b = _pick(rng, palette, 2)
    clouds = _periodic_noise(rng, int(rng.integers(2, 5)))
    strokes = _periodic_noise(rng, int(rng.integers(16, 28)))
    image = _blend(np.clip(clouds + 0.3 * (strokes - 0.5), 0.0, 1.0), a, b)
    return image * (0.93 + 0.07 * _periodic_noise(rng, 80))[..., None]


def _hexagons(rng: np.random.Generator, palette: tuple[Rgb, ...]) -> Image:
    """Hexagonal floor tiles of varied shades with dark joints (the Voronoi cells of a
    staggered lattice, periodic)."""
    tile, joint = _pick(rng, palette, 2)
    across, down = ((5, 6), (7, 8), (12, 14))[int(rng.integers(3))]
    rows, cols = _grid(1)
    nearest = np.full(rows.shape, np.inf)
    second = np.full(rows.shape, np.inf)
    cell = np.zeros(rows.shape, dtype=int)
    for j in range(down):
        for i in range(across):
            dy = np.abs(rows - (j + 0.5) / down)
            dx = np.abs(cols - (i + 0.5 + 0.5 * (j % 2)) / across % 1.0)
            distance = np.hypot(np.minimum(dy, 1 - dy), np.minimum(dx, 1 - dx))
            closer = distance < nearest
            second = np.where(closer, nearest, np.minimum(second, distance))
            nearest[closer], cell[closer] = distance[closer], j * across + i
    shade = rng.uniform(0.8, 1.0, across * down)[cell]
    image = tile * shade[..., None]
    image[second - nearest < 0.08 / across] = joint
    return image


TEXTURE_KINDS: dict[str, TextureKind] = {
    "checker": TextureKind(
        ((60, 60, 70), (200, 200, 205), (90, 110, 140), (230, 225, 210), (150, 40, 40)), _checker
    ),
    "wood": TextureKind(
        ((120, 80, 45), (165, 115, 70), (200, 160, 110), (95, 60, 35), (185, 140, 95)), _wood
    ),
    "tiles": TextureKind(
        ((225, 222, 212), (180, 190, 200), (140, 140, 135), (240, 240, 240), (205, 195, 175)),
        _tiles,
    ),
    "noise": TextureKind(
        ((235, 232, 225), (200, 205, 210), (215, 200, 185), (175, 185, 170), (245, 240, 230)),
        _noise,
    ),
    "bricks": TextureKind(
        ((160, 70, 50), (130, 55, 45), (190, 110, 80), (205, 200, 190), (110, 105, 100)), _bricks
    ),
    "dots": TextureKind(
        ((40, 130, 130), (220, 170, 40), (110, 60, 140), (250, 245, 235), (30, 50, 90)), _dots
    ),
    "waves": TextureKind(
        ((70, 140, 70), (230, 120, 40), (250, 220, 170), (35, 90, 60), (180, 210, 120)), _waves
    ),
    "stripes": TextureKind(
        ((70, 90, 110), (225, 215, 190), (120, 30, 35), (200, 210, 220), (45, 45, 45)), _stripes
    ),
    "mosaic": TextureKind(
        ((150, 160, 150), (95, 100, 120), (210, 190, 160), (175, 130, 105), (235, 235, 225)),
        _mosaic,
    ),
    "speckle": TextureKind(
        ((105, 100, 95), (170, 165, 160), (30, 30, 35), (215, 210, 200), (140, 120, 100)),
        _speckle,
    ),
    "plaid": TextureKind(
        ((60, 80, 50), (190, 60, 50), (220, 220, 200), (40, 60, 100), (160, 150, 90)), _plaid
    ),
    "concrete": TextureKind(
        ((128, 126, 121), (163, 160, 152), (97, 99, 104), (186, 181, 169), (141, 133, 124)),
        _concrete,
    ),
    "carpet": TextureKind(
        ((52, 70, 98), (122, 48, 60), (74, 96, 68), (152, 141, 118), (88, 58, 96)), _carpet
    ),
    "plaster": TextureKind(
        ((241, 231, 211), (196, 170, 131), (214, 184, 203), (168, 197, 184), (150, 135, 119)),
        _plaster,
    ),
    "hexagons": TextureKind(
        ((33, 37, 41), (201, 82, 31), (58, 142, 171), (212, 199, 58), (151, 157, 163)), _hexagons
    ),
}


def parse_procedural(spec: str) -> tuple[str, int]:
    """Split ``procedural:<kind>:<seed>`` into kind and seed.

    Raises:
        ValueError: not of that form, or an unknown kind.
    """
    parts = spec.split(":")
    if len(parts) != 3 or parts[0] + ":" != PROCEDURAL_PREFIX or not parts[2].isdigit():
        raise ValueError(f"expected 'procedural:<kind>:<seed>', got {spec!r}")
    if parts[1] not in TEXTURE_KINDS:
        raise ValueError(f"unknown texture kind {parts[1]!r} (known: {', '.join(TEXTURE_KINDS)})")
    return parts[1], int(parts[2])


def render_texture(kind: str, seed: int) -> Image:
    """The ``SIZE_PX`` x ``SIZE_PX`` RGB image (uint8) of a procedural texture.

    Raises:
        KeyError: unknown kind.
    """
    texture = TEXTURE_KINDS[kind]
    image = texture.draw(np.random.default_rng(seed), texture.palette)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def render_recoloured_texture(kind: str, seed: int) -> Image:
    """A texture of ``kind`` whose colours are drawn at random instead of from its palette."""
    rng = np.random.default_rng(seed)
    palette = tuple(tuple(int(c) for c in rng.integers(0, 256, 3)) for _ in range(5))
    image = TEXTURE_KINDS[kind].draw(rng, palette)  # type: ignore[arg-type]
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def recoloured_texture_file(kind: str, seed: int) -> Path:
    """The cached PNG of :func:`render_recoloured_texture`, generated if missing."""
    return _cached(
        f"{kind}-recoloured-{seed}-v{_FORMAT_VERSION}.png", render_recoloured_texture, kind, seed
    )


def cache_dir() -> Path:
    """Where generated textures are written (created on demand)."""
    return cache_root() / "textures"


def procedural_texture_file(spec: str) -> Path:
    """The cached PNG of a ``procedural:<kind>:<seed>`` texture, generated if missing.

    Raises:
        ValueError: a malformed spec or unknown kind.
    """
    kind, seed = parse_procedural(spec)
    return _cached(f"{kind}-{seed}-v{_FORMAT_VERSION}.png", render_texture, kind, seed)


def _cached(name: str, render: Callable[[str, int], Image], kind: str, seed: int) -> Path:
    """``cache_dir() / name``, written from ``render(kind, seed)`` if missing."""
    path = cache_dir() / name
    if not path.exists():
        with atomic_write(path) as partial:
            write_png(partial, render(kind, seed))
    return path


def write_png(path: Path, rgb: Image) -> None:
    """Write an ``(H, W, 3)`` uint8 image as an 8-bit RGB PNG (no dependency beyond zlib)."""
    height, width, _ = rgb.shape
    rows = np.concatenate([np.zeros((height, 1), np.uint8), rgb.reshape(height, -1)], axis=1)

    def chunk(tag: bytes, data: bytes) -> bytes:
        body = tag + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )
