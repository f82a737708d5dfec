// The shipped seamtrackd: no main-loop hook (see seamtrackd_loop_hook.hpp).
#include "service/seamtrackd_loop_hook.hpp"

namespace seamtrack::service {

std::unique_ptr<MainLoopHook> make_main_loop_hook() { return nullptr; }

}  // namespace seamtrack::service
