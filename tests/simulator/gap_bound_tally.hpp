// The tally of the broad phase's gap bounds against independent distances (the two
// *.GapBoundNeverExceedsTheDistance tests): violations (a bound beyond the distance), and for the
// apart pairs how many got a positive bound and how close it came.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

namespace tumbler::testing {

struct GapBoundTally {
  int violations = 0, apart = 0, bounded = 0;
  double worst = -1e300, ratio_sum = 0.0;
  // `dist`: the distance (0 for overlapping bodies), `size` the body size for the tolerance.
  void add(double bound, double dist, double size) {
    worst = std::max(worst, (bound - dist) / size);
    if (bound > dist + 1e-12 * size) ++violations;
    if (dist > 0) {
      ++apart;
      if (bound > 0) ++bounded, ratio_sum += bound / dist;
    }
  }
  // Prints the tally and checks it: no violation, a positive bound for over a quarter of the apart
  // pairs (else the bound would save nothing).
  void check(double ar) const {
    std::printf("AR %4.2f: %d of %d apart pairs with a positive bound, mean bound / distance %.2f; "
                "largest (bound - distance) / size %.2e\n",
                ar, bounded, apart, bounded ? ratio_sum / bounded : 0.0, worst);
    EXPECT_EQ(violations, 0) << "AR " << ar;
    EXPECT_GT(bounded, apart / 4) << "AR " << ar;
  }
};

}  // namespace tumbler::testing
