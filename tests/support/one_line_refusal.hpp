// The message of a refusal an operator reads: `call` must throw `Refusal`, whose
// what() is one line. Returns the message (and prints it, so a test's log shows
// what the user would see); a test failure when nothing or something else is thrown.
#pragma once

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <utility>

namespace seamtrack::test {

template <class Refusal, class F>
std::string one_line_refusal(F&& call) {
    try {
        std::forward<F>(call)();
    } catch (const Refusal& e) {
        const std::string m = e.what();
        EXPECT_EQ(m.find('\n'), std::string::npos) << "one line: " << m;
        std::printf("refused: %s\n", m.c_str());
        return m;
    }
    ADD_FAILURE() << "not refused";
    return "";
}

}  // namespace seamtrack::test
