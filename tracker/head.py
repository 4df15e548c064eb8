"""Head (start node P0) position by normalised template matching, as in the paper's section 4.

The template is a square of side ≈ ``template_scale`` × head radius around the head centre, so it holds
the head and a rim of its surroundings and scales with the figure. Matching is cv2.matchTemplate with
TM_CCOEFF_NORMED (insensitive to gain and offset changes) in a window around the predicted centre, refined
to sub-pixel by a parabola through the peak and its neighbours. Images may be uint8 or float 2D arrays
(e.g. gray × silhouette); they are matched as float32.
"""

from __future__ import annotations

import cv2
import numpy as np


def _as_float(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(f"expected a 2D grayscale image, got shape {image.shape}")
    return image.astype(np.float32, copy=False)


def _parabola_offset(left: float, mid: float, right: float) -> float:
    """Sub-sample offset of the vertex of the parabola through (−1, left), (0, mid), (1, right)."""
    curv = left - 2.0 * mid + right
    if not curv < 0:  # not a strict maximum (flat or NaN): stay on the sample
        return 0.0
    return float(np.clip(0.5 * (left - right) / curv, -0.5, 0.5))


class HeadTracker:
    """Tracks the head centre from frame to frame with a slowly refreshed template."""

    def __init__(
        self,
        radius_px: float,
        template_scale: float = 2.4,
        refresh_threshold: float = 0.8,
        refresh_weight: float = 0.3,
    ) -> None:
        if radius_px <= 0 or template_scale <= 0 or not 0 < refresh_weight <= 1:
            raise ValueError("need radius_px > 0, template_scale > 0 and 0 < refresh_weight ≤ 1")
        self.radius_px = float(radius_px)
        self.half = max(1, round(0.5 * (template_scale * radius_px - 1.0)))  # side 2·half + 1 ≈ scale·r
        self.refresh_threshold = float(refresh_threshold)
        self.refresh_weight = float(refresh_weight)
        self.template: np.ndarray | None = None
        self.offset = np.zeros(2)  # head centre (x, y) relative to the template's top-left pixel

    @property
    def full_side(self) -> int:
        """Side in pixels of an unclipped template."""
        return 2 * self.half + 1

    @property
    def has_template(self) -> bool:
        """False until ``init`` cut a template (it leaves none if the head is essentially outside)."""
        return self.template is not None

    def init(self, image: np.ndarray, center: np.ndarray) -> bool:
        """Cut the template around ``center`` (x, y), clipped to the image if the head is partly outside.

        Returns False (and leaves no template) when less than 2×2 pixels of it are inside the image.
        """
        img = _as_float(image)
        h, w = img.shape
        cx, cy = float(center[0]), float(center[1])
        x0, y0 = round(cx) - self.half, round(cy) - self.half
        x1, y1 = x0 + self.full_side, y0 + self.full_side
        xa, ya, xb, yb = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        if xb - xa < 2 or yb - ya < 2:
            self.template = None
            return False
        self.template = img[ya:yb, xa:xb].copy()
        self.offset = np.array([cx - xa, cy - ya])
        return True

    def locate(
        self, image: np.ndarray, predicted_center: np.ndarray, search_radius: float
    ) -> tuple[np.ndarray, float]:
        """Best head centre (x, y) within ±search_radius px of the prediction, and its score in [−1, 1].

        Returns the prediction with score −1 when the clipped window cannot hold the template, or when
        there is no template yet.
        """
        img = np.asarray(image)  # only the window is converted to float32 (the same values)
        if img.ndim != 2:
            raise ValueError(f"expected a 2D grayscale image, got shape {img.shape}")
        pred = np.asarray(predicted_center, dtype=float)
        if self.template is None:
            return pred.copy(), -1.0
        th, tw = self.template.shape
        r = max(0, round(search_radius))
        # Template top-left positions to try, then the image window that holds them (clipped).
        px, py = round(pred[0] - self.offset[0]), round(pred[1] - self.offset[1])
        xa, ya = max(px - r, 0), max(py - r, 0)
        xb, yb = min(px + r + tw, img.shape[1]), min(py + r + th, img.shape[0])
        if xb - xa < tw or yb - ya < th:
            return pred.copy(), -1.0
        res = cv2.matchTemplate(_as_float(img[ya:yb, xa:xb]), self.template, cv2.TM_CCOEFF_NORMED)
        res = np.clip(np.nan_to_num(res, nan=-1.0, posinf=-1.0, neginf=-1.0), -1.0, 1.0)
        iy, ix = np.unravel_index(int(np.argmax(res)), res.shape)
        score = float(res[iy, ix])
        dx = _parabola_offset(res[iy, ix - 1], score, res[iy, ix + 1]) if 0 < ix < res.shape[1] - 1 else 0.0
        dy = _parabola_offset(res[iy - 1, ix], score, res[iy + 1, ix]) if 0 < iy < res.shape[0] - 1 else 0.0
        center = np.array([xa + ix + dx, ya + iy + dy]) + self.offset
        return center, score

    def refresh(self, image: np.ndarray, center: np.ndarray, score: float) -> bool:
        """Blend the patch at ``center`` into the template if ``score`` ≥ the threshold; True if it did.

        A template clipped at the border (or missing) is replaced by a full one once it fits; a patch that
        would leave the image is skipped, keeping the template whole.
        """
        if not score >= self.refresh_threshold:
            return False
        img = _as_float(image)
        h, w = img.shape
        cx, cy = float(center[0]), float(center[1])
        th, tw = (0, 0) if self.template is None else self.template.shape
        if (th, tw) != (self.full_side, self.full_side):
            full_fits = self.half <= cx <= w - 1 - self.half and self.half <= cy <= h - 1 - self.half
            if full_fits:
                self.init(img, center)
            return full_fits
        x0, y0 = cx - self.offset[0], cy - self.offset[1]
        if x0 < 0 or y0 < 0 or x0 + tw - 1 > w - 1 or y0 + th - 1 > h - 1:
            return False
        # Resample so the new patch's grid has the head at the same sub-pixel offset as the template's.
        patch = cv2.getRectSubPix(img, (tw, th), (x0 + 0.5 * (tw - 1), y0 + 0.5 * (th - 1)))
        wgt = self.refresh_weight
        self.template = ((1.0 - wgt) * self.template + wgt * patch).astype(np.float32)
        return True
