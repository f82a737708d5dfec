// Whether this test binary is built with a sanitizer (ASan/UBSan or TSan), and
// what that means for the checks:
// - timing: under a sanitizer the service runs several times slower and its
//   threads are scheduled unevenly (TSan delays Aravis' stream thread, so
//   frames arrive, and are stamped, in bursts). Bounds about speed or timing --
//   a rate, replies per second, a gap in milliseconds -- are checked in release
//   runs only; everything about correctness is checked in every build.
// - memory: under ASan freed memory sits in the quarantine, so RSS grows
//   without a leak (LeakSanitizer at exit is the check there); TSan's shadow
//   memory grows with every new thread and address.
#pragma once

namespace seamtrack::test {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kSanitizerBuild = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
inline constexpr bool kSanitizerBuild = true;
#else
inline constexpr bool kSanitizerBuild = false;
#endif
#else
inline constexpr bool kSanitizerBuild = false;
#endif

inline constexpr bool kTimingMeaningful = !kSanitizerBuild;
inline constexpr bool kRssMeaningful = !kSanitizerBuild;

}  // namespace seamtrack::test
