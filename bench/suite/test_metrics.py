#!/usr/bin/python3
"""Unit test of the benchmark suite's error metrics against differences known in closed form.
Registered with ctest (label unit) by bench/suite/CMakeLists.txt; runs in well under a second."""
import os
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import metrics  # noqa: E402


def grid(n, lo=-1.0, hi=1.0):
    """Cell centres of n cells on [lo, hi] (docs/fields-format.md)."""
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n


class RelRms(unittest.TestCase):
    def test_constant_offset_gives_offset_over_value(self):
        ref = np.full((7, 9), 2.0)
        mask = np.ones((7, 9), bool)
        self.assertAlmostEqual(metrics.rel_rms(ref + 0.5, ref, mask), 0.25, places=15)

    def test_offset_on_a_varying_field(self):
        # ref = 1 on half the points and 3 on the other half, a = ref + k:
        # sqrt(n k² / (n/2 (1 + 9))) = k sqrt(2/10).
        ref = np.ones((4, 6))
        ref[:, 3:] = 3.0
        k = 0.3
        got = metrics.rel_rms(ref + k, ref, np.ones_like(ref, bool))
        self.assertAlmostEqual(got, k * np.sqrt(0.2), places=14)

    def test_tensor_uses_the_frobenius_norm(self):
        eye = np.broadcast_to(np.eye(3), (5, 5, 3, 3)).copy()
        a = eye.copy()
        a[..., 0, 1] = 0.1  # |a − ref|_F = 0.1, |ref|_F = sqrt(3)
        self.assertAlmostEqual(metrics.rel_rms(a, eye, np.ones((5, 5), bool)), 0.1 / np.sqrt(3), places=14)

    def test_mask_and_nan_points_are_left_out(self):
        ref = np.full((3, 3), 1.0)
        a = ref.copy()
        a[0, 0] = 100.0       # outside the mask
        a[1, 1] = np.nan      # undefined
        a[2, 2] = 1.2         # the only error that counts
        mask = np.ones((3, 3), bool)
        mask[0, 0] = False
        # 7 valid points, one with error 0.2: sqrt(0.04 / 7)
        self.assertAlmostEqual(metrics.rel_rms(a, ref, mask), np.sqrt(0.04 / 7), places=14)

    def test_bad_input_is_an_error(self):
        ref = np.ones((2, 2))
        with self.assertRaises(ValueError):
            metrics.rel_rms(ref, ref, np.zeros((2, 2), bool))
        with self.assertRaises(ValueError):
            metrics.rel_rms(ref, np.zeros((2, 2)), np.ones((2, 2), bool))
        with self.assertRaises(ValueError):
            metrics.rel_rms(np.ones((2, 3)), ref, np.ones((2, 2), bool))


class RelMax(unittest.TestCase):
    def test_largest_difference_over_largest_value(self):
        ref = np.array([[1.0, -4.0], [2.0, 0.5]])
        a = ref + np.array([[0.0, 0.1], [-0.3, 0.0]])
        self.assertAlmostEqual(metrics.rel_max(a, ref, np.ones((2, 2), bool)), 0.3 / 4.0, places=15)
        mask = np.array([[True, False], [False, True]])  # only the points without a difference
        self.assertEqual(metrics.rel_max(a, ref, mask), 0.0)


class Means(unittest.TestCase):
    def test_masked_mean_and_rel_diff(self):
        a = np.arange(12.0).reshape(3, 4)
        mask = a >= 8            # 8, 9, 10, 11
        self.assertEqual(metrics.masked_mean(a, mask), 9.5)
        self.assertAlmostEqual(metrics.rel_diff(9.5, 10.0), 0.05, places=15)
        with self.assertRaises(ValueError):
            metrics.rel_diff(1.0, 0.0)


class Bilinear(unittest.TestCase):
    def test_linear_field_is_reproduced_exactly(self):
        xc, zc = grid(20), grid(20)
        xf, zf = grid(120), grid(120)
        lin = lambda x, z: 2.0 + 3.0 * x[None, :] - 1.5 * z[:, None]  # noqa: E731
        got = metrics.bilinear(lin(xc, zc), xc, zc, xf, zf)
        inside = np.isfinite(got)
        # cell centres of the fine grid beyond the coarse grid's outermost centres are NaN
        self.assertEqual(inside.sum(), ((xf >= xc[0]) & (xf <= xc[-1])).sum() ** 2)
        np.testing.assert_allclose(got[inside], lin(xf, zf)[inside], rtol=0, atol=1e-13)

    def test_quadratic_error_at_midpoints_is_h2_over_4(self):
        # f = x²: the linear interpolant between x_i and x_i + h misses by h²/4 at the midpoint.
        xc = grid(10)
        h = xc[1] - xc[0]
        zc = grid(3)
        f = np.broadcast_to(xc[None, :] ** 2, (3, 10))
        xm = 0.5 * (xc[:-1] + xc[1:])
        got = metrics.bilinear(f, xc, zc, xm, zc)
        np.testing.assert_allclose(got - xm[None, :] ** 2, h * h / 4, rtol=1e-12)

    def test_tensor_components_interpolate_independently(self):
        xc, zc = grid(4), grid(5)
        f = np.zeros((5, 4, 3, 3))
        f[..., 0, 0] = xc[None, :]
        f[..., 2, 1] = zc[:, None]
        xq, zq = np.array([0.1]), np.array([-0.3])
        got = metrics.bilinear(f, xc, zc, xq, zq)
        self.assertEqual(got.shape, (1, 1, 3, 3))
        self.assertAlmostEqual(got[0, 0, 0, 0], 0.1, places=14)
        self.assertAlmostEqual(got[0, 0, 2, 1], -0.3, places=14)
        self.assertEqual(got[0, 0, 1, 1], 0.0)

    def test_nan_neighbour_spreads(self):
        xc, zc = grid(4), grid(4)
        f = np.ones((4, 4))
        f[1, 1] = np.nan
        got = metrics.bilinear(f, xc, zc, xc, zc)
        # a query point is NaN when its interpolation cell has the NaN node as a corner: at node
        # (k, i) the cell is [z_k, z_k+1] x [x_i, x_i+1] (the last node uses the cell below it)
        expected = np.zeros((4, 4), bool)
        expected[0:2, 0:2] = True
        np.testing.assert_array_equal(np.isnan(got), expected)
        self.assertTrue(np.all(got[~expected] == 1.0))


class Noise(unittest.TestCase):
    def test_two_halves_differing_by_2k_give_k(self):
        ref = np.full((4, 4), 5.0)
        noise = metrics.half_difference_noise(ref + 0.1, ref - 0.1, ref, np.ones((4, 4), bool))
        self.assertAlmostEqual(noise, 0.1 / 5.0, places=14)


class FloatRounding(unittest.TestCase):
    def test_rounded_values_are_within_half_an_ulp_and_a_changed_value_is_not(self):
        rng = np.random.default_rng(3)
        d = rng.uniform(-20, 20, size=1000)
        s = d.astype(np.float32)
        self.assertLessEqual(metrics.float_rounding_ulps(s, d), 0.5)
        s2 = s.copy()
        s2[17] = np.nextafter(s2[17], np.float32(np.inf))
        s2[17] = np.nextafter(s2[17], np.float32(np.inf))
        self.assertGreater(metrics.float_rounding_ulps(s2, d), 1.0)


if __name__ == "__main__":
    unittest.main(verbosity=1)
