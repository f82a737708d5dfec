// The spacing self-check (service/daemon/spacing_check.hpp): a robust, lasting
// comparison of the measured spacing with the prior.
#include <gtest/gtest.h>

#include "service/daemon/spacing_check.hpp"

using seamtrack::service::SpacingCheck;
using seamtrack::service::SpacingCheckConfig;

TEST(SpacingCheck, TwentyPercentOffFiresOnceTheWindowIsFull) {
    SpacingCheck c(SpacingCheckConfig{0.1, 10});
    for (int i = 0; i < 9; ++i) {
        c.add(42.0, 35.0);
        EXPECT_FALSE(c.state().mismatch) << "judged before the window is full, frame " << i;
    }
    c.add(42.0, 35.0);
    EXPECT_TRUE(c.state().mismatch);
    EXPECT_NEAR(c.state().ratio, 1.2, 1e-9);
    EXPECT_NEAR(c.state().measured_mm, 42.0, 1e-9);
}

TEST(SpacingCheck, AtThePriorNeverFiresAndOutliersDoNotMoveIt) {
    SpacingCheck c(SpacingCheckConfig{0.1, 10});
    for (int i = 0; i < 100; ++i) {
        // Every fourth frame a wild outlier (another edge picked up): the median ignores it.
        c.add(i % 4 == 0 ? 60.0 : 35.0 + 0.1 * (i % 3 - 1), 35.0);
        EXPECT_FALSE(c.state().mismatch) << "frame " << i;
    }
    EXPECT_NEAR(c.state().ratio, 1.0, 0.01);
}

TEST(SpacingCheck, ANewPriorStartsANewWindowAndRecoveryClearsIt) {
    SpacingCheck c(SpacingCheckConfig{0.1, 5});
    for (int i = 0; i < 5; ++i) c.add(42.0, 35.0);
    ASSERT_TRUE(c.state().mismatch);
    // The PLC (or a job) sets the prior to what is measured: a new window, no warning.
    c.add(42.0, 42.0);
    EXPECT_FALSE(c.state().mismatch);
    EXPECT_EQ(c.state().frames, 1u);
    for (int i = 0; i < 5; ++i) c.add(42.0, 42.0);
    EXPECT_FALSE(c.state().mismatch);
    // Mismatch comes and goes with the median: 3 of 5 off raise it, 3 of 5 back clear it.
    for (int i = 0; i < 3; ++i) c.add(30.0, 42.0);
    EXPECT_TRUE(c.state().mismatch);
    for (int i = 0; i < 3; ++i) c.add(42.0, 42.0);
    EXPECT_FALSE(c.state().mismatch);
    c.reset();
    EXPECT_EQ(c.state().frames, 0u);
    EXPECT_EQ(c.state().ratio, 0.0);
}
