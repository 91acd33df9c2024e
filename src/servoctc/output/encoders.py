"""Encoders of animation frames: GIF (Pillow) and MP4 (imageio-ffmpeg's bundled ffmpeg).

Each takes the frames as RGB arrays ``(height, width, 3)`` of ``uint8`` and returns the
stored image size ``(width, height)`` in pixels.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

__all__ = ["write_gif", "write_mp4"]


def write_gif(frames: Iterable[np.ndarray], path: Path, duration_ms: int) -> tuple[int, int]:
    """Write ``frames`` to the GIF ``path``, each shown ``duration_ms`` (a multiple of
    10 ms: GIF delays are whole hundredths of a second), looping. One palette for all
    frames (median cut over a sample of them), no dithering: unchanged pixels keep their
    index, so Pillow stores only what moved."""
    from PIL import Image

    rgb = list(frames)
    sample = rgb[:: max(1, len(rgb) // 8)]
    montage = Image.fromarray(np.concatenate(sample, axis=0))
    palette = montage.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in rgb]
    first = images[0]
    first.save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=duration_ms,
        loop=0,
        optimize=False,
        disposal=1,
    )
    return first.size


def write_mp4(frames: Iterable[np.ndarray], path: Path, fps: float) -> tuple[int, int]:
    """Write ``frames`` to the MP4 ``path`` at ``fps`` frames per second (H.264, yuv420p),
    each padded with white to a multiple of 16 pixels (the codec's macro block)."""
    import imageio_ffmpeg

    writer = None
    size = (0, 0)
    try:
        for f in frames:
            h, w = f.shape[:2]
            H, W = -(-h // 16) * 16, -(-w // 16) * 16
            if (H, W) != (h, w):
                pad = np.full((H, W, 3), 255, dtype=np.uint8)
                pad[:h, :w] = f
                f = pad
            if writer is None:
                size = (W, H)
                writer = imageio_ffmpeg.write_frames(
                    str(path),
                    size,
                    fps=fps,
                    codec="libx264",
                    pix_fmt_in="rgb24",
                    pix_fmt_out="yuv420p",
                    quality=7,
                    macro_block_size=16,
                    ffmpeg_log_level="error",
                )
                writer.send(None)
            writer.send(np.ascontiguousarray(f))
    finally:
        if writer is not None:
            writer.close()
    return size
