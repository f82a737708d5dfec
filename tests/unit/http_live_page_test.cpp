// Static checks on the live page's HTML (the browser test is in tests/integration).
#include "service/http/http_server.hpp"

#include <gtest/gtest.h>

#include <string>

namespace {

using seamtrack::service::http::live_page_html;

TEST(HttpLivePage, IsACompleteHtmlDocument) {
    const std::string& p = live_page_html();
    EXPECT_EQ(p.rfind("<!doctype html>", 0), 0u);
    EXPECT_NE(p.find("</html>"), std::string::npos);
    EXPECT_NE(p.find("name=\"viewport\""), std::string::npos);
    EXPECT_LT(p.size(), 64u * 1024u);
    EXPECT_EQ(&p, &live_page_html());  // one static instance
}

TEST(HttpLivePage, HasTheIdsTheBrowserTestReads) {
    const std::string& p = live_page_html();
    for (const char* id : {"groove-offset", "calibration-offset", "groove-confidence", "calibration-confidence",
                           "mode", "valid", "snapshot", "spacing", "age", "camera-state", "camera-fps",
                           "engine-fps", "latency", "plc-clients", "uptime", "version", "banner", "history"}) {
        EXPECT_NE(p.find(std::string("id=\"") + id + "\""), std::string::npos) << id;
    }
    EXPECT_NE(p.find("data-status"), std::string::npos);
    EXPECT_NE(p.find("dataset.loaded"), std::string::npos);
}

TEST(HttpLivePage, IsSelfContained) {
    const std::string& p = live_page_html();
    for (const char* outside : {"http://", "https://", "<link", "<script src", "@import"})
        EXPECT_EQ(p.find(outside), std::string::npos) << outside;
}

TEST(HttpLivePage, UsesTheServedEndpoints) {
    const std::string& p = live_page_html();
    for (const char* used :
         {"\"/status?t=\"", "\"/snapshot.jpg?t=\"", "AbortController", "NO DATA \\u2014 service not answering"})
        EXPECT_NE(p.find(used), std::string::npos) << used;
}

}  // namespace
