// Placeholder until the live page lands.
#include "service/http/http_server.hpp"

namespace seamtrack::service::http {
const std::string& live_page_html() {
    static const std::string page = "<!doctype html><title>seamtrack</title>";
    return page;
}
}  // namespace seamtrack::service::http
