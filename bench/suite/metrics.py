"""Error metrics between coarse-grained fields (tested by test_metrics.py).

Fields are numpy arrays on an x-z grid of cell centres, shape [nz, nx] plus trailing component
axes (vectors [nz, nx, 3], tensors [nz, nx, 3, 3]). NaN marks an undefined value
(docs/fields-format.md) and is left out of every metric.
"""
import numpy as np


def point_norm2(a):
    """|a|² per grid point: the square, summed over the component axes (Frobenius for tensors)."""
    a = np.asarray(a, dtype=float)
    return (a * a).reshape(a.shape[0], a.shape[1], -1).sum(axis=2)


def valid_points(mask, *fields):
    """mask (bool [nz, nx]) restricted to the points where every field is finite in every component."""
    ok = np.asarray(mask, dtype=bool).copy()
    for f in fields:
        f = np.asarray(f, dtype=float)
        ok &= np.isfinite(f.reshape(f.shape[0], f.shape[1], -1)).all(axis=2)
    return ok


def rel_rms(a, ref, mask):
    """Relative RMS error of field a against ref over the mask:
        sqrt( Σ_p |a_p − ref_p|² / Σ_p |ref_p|² ),
    p over the mask's points where both are defined, |·| the Euclidean (Frobenius) norm of the
    components. Two fields differing by a constant k where ref = r everywhere give |k|/|r|."""
    a = np.asarray(a, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if a.shape != ref.shape:
        raise ValueError(f"rel_rms: shapes differ, {a.shape} against {ref.shape}")
    ok = valid_points(mask, a, ref)
    if not ok.any():
        raise ValueError("rel_rms: no grid point where the mask is set and both fields are defined")
    den = point_norm2(ref)[ok].sum()
    if den == 0:
        raise ValueError("rel_rms: the reference field is zero on every point of the mask")
    return float(np.sqrt(point_norm2(a - ref)[ok].sum() / den))


def rel_max(a, ref, mask):
    """Largest point difference relative to the field's largest value over the mask:
        max_p |a_p − ref_p| / max_p |ref_p|   (|·| as in rel_rms)."""
    a = np.asarray(a, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if a.shape != ref.shape:
        raise ValueError(f"rel_max: shapes differ, {a.shape} against {ref.shape}")
    ok = valid_points(mask, a, ref)
    if not ok.any():
        raise ValueError("rel_max: no grid point where the mask is set and both fields are defined")
    den = np.sqrt(point_norm2(ref)[ok].max())
    if den == 0:
        raise ValueError("rel_max: the reference field is zero on every point of the mask")
    return float(np.sqrt(point_norm2(a - ref)[ok].max()) / den)


def masked_mean(a, mask):
    """Plain mean of a scalar field over the mask's points where it is defined."""
    a = np.asarray(a, dtype=float)
    ok = valid_points(mask, a)
    if not ok.any():
        raise ValueError("masked_mean: no defined grid point in the mask")
    return float(a[ok].mean())


def rel_diff(x, ref):
    """|x − ref| / |ref| for two numbers (ref ≠ 0)."""
    if ref == 0:
        raise ValueError("rel_diff: the reference value is 0")
    return abs(float(x) - float(ref)) / abs(float(ref))


def bilinear(field, x, z, xq, zq):
    """Bilinear interpolation of a field on the grid (z rows, x columns; ascending cell centres)
    at the points of the grid (zq rows, xq columns). Points outside [x[0], x[-1]] × [z[0], z[-1]]
    and points next to an undefined value get NaN. Exact for fields linear in x and z."""
    field = np.asarray(field, dtype=float)
    x, z, xq, zq = (np.asarray(v, dtype=float) for v in (x, z, xq, zq))
    if field.shape[:2] != (len(z), len(x)):
        raise ValueError(f"bilinear: field shape {field.shape[:2]} does not match the grid ({len(z)}, {len(x)})")
    if len(x) < 2 or len(z) < 2:
        raise ValueError("bilinear: needs at least 2 grid points along each axis")
    ix, wx, okx = _cell(x, xq)
    iz, wz, okz = _cell(z, zq)
    extra = (1,) * (field.ndim - 2)
    f00 = field[iz][:, ix]
    f01 = field[iz][:, ix + 1]
    f10 = field[iz + 1][:, ix]
    f11 = field[iz + 1][:, ix + 1]
    wxg = wx.reshape((1, -1) + extra)
    wzg = wz.reshape((-1, 1) + extra)
    out = (1 - wzg) * ((1 - wxg) * f00 + wxg * f01) + wzg * ((1 - wxg) * f10 + wxg * f11)
    out[~okz, ...] = np.nan
    out[:, ~okx, ...] = np.nan
    return out


def _cell(c, cq):
    """Index of the interval of c holding each cq, the weight of its upper end, and inside flags."""
    inside = (cq >= c[0] - 1e-12 * abs(c[-1] - c[0])) & (cq <= c[-1] + 1e-12 * abs(c[-1] - c[0]))
    i = np.clip(np.searchsorted(c, cq, side="right") - 1, 0, len(c) - 2)
    w = np.clip((cq - c[i]) / (c[i + 1] - c[i]), 0.0, 1.0)
    return i, w, inside


def half_difference_noise(block_a, block_b, ref, mask):
    """Sampling noise of a window mean from its two halves: the two half-window means a, b of one
    quantity are independent estimates with the variance 2s² of a half when the full mean has s²,
    so s ≈ |a − b|/2. Returned relative to ref in the rel_rms norm: rel_rms(a, b) · |b|/|ref| / 2."""
    ok = valid_points(mask, block_a, block_b, ref)
    if not ok.any():
        raise ValueError("half_difference_noise: no defined grid point in the mask")
    diff = point_norm2(np.asarray(block_a, float) - np.asarray(block_b, float))[ok].sum()
    den = point_norm2(ref)[ok].sum()
    if den == 0:
        raise ValueError("half_difference_noise: the reference field is zero on every point of the mask")
    return float(0.5 * np.sqrt(diff / den))


def float_rounding_ulps(single, double):
    """Largest |single − double| in units of the float32 spacing at double's value: 0.5 or less
    when single is double rounded to float32 (to nearest), more when they are different numbers."""
    s = np.asarray(single, dtype=np.float64)
    d = np.asarray(double, dtype=np.float64)
    if s.shape != d.shape:
        raise ValueError(f"float_rounding_ulps: shapes differ, {s.shape} against {d.shape}")
    spacing = np.spacing(np.abs(d).astype(np.float32)).astype(np.float64)
    return float(np.max(np.abs(s - d) / spacing)) if s.size else 0.0
