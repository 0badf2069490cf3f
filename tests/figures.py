"""Small helpers for the tests of written figures: what a PNG shows, read back from its
pixels (matplotlib's own reader), not from the figure object that drew it."""

import numpy as np


def png_pixels(path) -> np.ndarray:
    """(H, W, 3) RGB values in [0, 1] of the PNG at ``path``."""
    import matplotlib.image

    return matplotlib.image.imread(str(path))[..., :3]


def colour_pixels(pixels: np.ndarray, colour: str, tol: float = 0.02) -> int:
    """How many pixels have ``colour`` (hex), each channel within ``tol``."""
    from matplotlib.colors import to_rgb

    return int((np.abs(pixels - np.array(to_rgb(colour))) <= tol).all(axis=-1).sum())


def drawn_share(pixels: np.ndarray) -> float:
    """The share of pixels that are not white."""
    return float((pixels < 0.98).any(axis=-1).mean())
