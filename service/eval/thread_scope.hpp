// OpenCV's thread count for the length of an evaluation, restored afterwards so
// in-process callers (tests) are not affected. Internal to service/eval.
#pragma once

#include <opencv2/core/utility.hpp>

namespace seamtrack::eval {

struct ThreadScope {
    int saved = cv::getNumThreads();
    explicit ThreadScope(int n) {
        // cv::setNumThreads(0) would mean "no threading"; negative resets to all cores.
        cv::setNumThreads(n > 0 ? n : -1);
    }
    ~ThreadScope() { cv::setNumThreads(saved); }
    ThreadScope(const ThreadScope&) = delete;
    ThreadScope& operator=(const ThreadScope&) = delete;
};

}  // namespace seamtrack::eval
