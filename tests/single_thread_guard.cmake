# seamtrack_single_thread_guard(DIR FILE...): a configure error when a test file
# listed as single-threaded (tests/CMakeLists.txt, SEAMTRACK_SINGLE_THREAD_UNIT_TESTS;
# those are left out of the TSan build) uses a thread primitive itself, or
# includes a project header ("dir/x.hpp") whose text or whose .cpp uses one.
# A net, not a proof: it reads one level of includes, and the list's rule
# (nothing the file runs starts a thread) still has to be checked by whoever
# adds a file. A file the guard refuses belongs in unit_tests (TSan runs it).
# An edit of a listed test file re-runs the configure (and so the guard); an
# edit of the product code it includes does not (that would reconfigure on
# most edits of vision/): CI configures from scratch, so the guard runs there.
function(seamtrack_single_thread_guard dir)
  # std::thread / std::jthread / std::async, <thread> / <future>, pthread_create,
  # the eval tools' thread-count scope (service/eval/thread_scope.hpp).
  set(thread_re "std::(j?thread|async)[^_a-zA-Z0-9]|#include <(thread|future)>|pthread_create|ThreadScope")
  foreach(f IN LISTS ARGN)
    set(path ${dir}/${f})
    if(NOT EXISTS ${path})
      message(FATAL_ERROR "tests: single-thread list names ${f}, which is not in ${dir}")
    endif()
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${path})
    file(STRINGS ${path} hits REGEX "${thread_re}")
    if(hits)
      message(FATAL_ERROR "tests: ${f} is in the single-thread list (left out of TSan) but uses a thread:\n  ${hits}\n"
                          "Move it out of SEAMTRACK_SINGLE_THREAD_UNIT_TESTS (tests/CMakeLists.txt).")
    endif()
    file(STRINGS ${path} includes REGEX "^#include \"[^\"]+\"")
    foreach(line IN LISTS includes)
      string(REGEX REPLACE "^#include \"([^\"]+)\".*" "\\1" header "${line}")
      string(REGEX REPLACE "\\.(hpp|h)$" ".cpp" source "${header}")
      foreach(candidate IN ITEMS ${header} ${source})
        set(cpath ${PROJECT_SOURCE_DIR}/${candidate})
        if(EXISTS ${cpath})
          file(STRINGS ${cpath} hits REGEX "${thread_re}")
          if(hits)
            message(FATAL_ERROR "tests: ${f} is in the single-thread list (left out of TSan) but includes "
                                "${header}, and ${candidate} uses a thread:\n  ${hits}\n"
                                "Move it out of SEAMTRACK_SINGLE_THREAD_UNIT_TESTS (tests/CMakeLists.txt).")
          endif()
        endif()
      endforeach()
    endforeach()
  endforeach()
endfunction()
