// The dataset tests' one check of a refusal: malformed input must end in a
// DatasetError with a one-line message that names what is wrong.
#pragma once

#include <initializer_list>
#include <string>

#include <gtest/gtest.h>

#include "dataset/dataset.hpp"

namespace seamtrack::test {

// Expects f() to throw a DatasetError whose one-line message contains every needle.
template <class F>
void expect_dataset_error(F&& f, std::initializer_list<std::string> needles) {
    try {
        f();
        ADD_FAILURE() << "no DatasetError";
    } catch (const eval::DatasetError& e) {
        const std::string msg = e.what();
        EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
        for (const auto& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << "'" << n << "' not in: " << msg;
    }
}

}  // namespace seamtrack::test
