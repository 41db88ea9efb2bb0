// The dashboard's gate (host_sim/src/dashboard/http_guard.hpp): a request is
// served only with the token, under one of the server's own Host names, and
// from no foreign Origin; everything else gets the reason. Each rule is
// checked on its own, so that a rule taken out fails here.
#include <gtest/gtest.h>

#include <set>

#include "http_guard.hpp"

namespace {

using ballwheel::sim::dashboard::HttpGuard;
using ballwheel::sim::dashboard::host_names;
using ballwheel::sim::dashboard::query_value;
using ballwheel::sim::dashboard::random_token;

const std::string kToken = "0123456789abcdef0123456789abcdef";
HttpGuard guard() { return HttpGuard(kToken, host_names("127.0.0.1", 8080)); }
const std::string kGood = "/app.js?token=" + kToken;

TEST(HttpGuard, ServesTheTokenUnderItsOwnHostAndOrigin) {
  EXPECT_EQ(guard().check("GET", kGood, "127.0.0.1:8080", std::nullopt), "");
  EXPECT_EQ(guard().check("GET", kGood, "localhost:8080", std::nullopt), "");
  EXPECT_EQ(guard().check("GET", kGood, "127.0.0.1:8080", std::string_view("http://127.0.0.1:8080")), "");
  EXPECT_EQ(guard().check("GET", "/ws?a=1&token=" + kToken + "&b=2", "[::1]:8080", std::string_view("http://localhost:8080")), "");
}

TEST(HttpGuard, RefusesAMissingOrWrongToken) {
  EXPECT_NE(guard().check("GET", "/app.js", "127.0.0.1:8080", std::nullopt).find("token"), std::string::npos);
  EXPECT_NE(guard().check("GET", "/app.js?token=", "127.0.0.1:8080", std::nullopt), "");
  EXPECT_NE(guard().check("GET", "/app.js?token=" + kToken.substr(1), "127.0.0.1:8080", std::nullopt), "");
  EXPECT_NE(guard().check("GET", "/app.js?token=" + kToken + "0", "127.0.0.1:8080", std::nullopt), "");
  EXPECT_NE(guard().check("GET", "/app.js?xtoken=" + kToken, "127.0.0.1:8080", std::nullopt), "");
}

TEST(HttpGuard, RefusesAForeignHost) {  // DNS rebinding: the attacker's name resolves to 127.0.0.1
  EXPECT_NE(guard().check("GET", kGood, "evil.example:8080", std::nullopt).find("Host"), std::string::npos);
  EXPECT_NE(guard().check("GET", kGood, "127.0.0.1:8081", std::nullopt), "");
  EXPECT_NE(guard().check("GET", kGood, "", std::nullopt), "");
}

TEST(HttpGuard, RefusesAForeignOrigin) {  // a page elsewhere calling the dashboard
  EXPECT_NE(guard().check("GET", kGood, "127.0.0.1:8080", std::string_view("http://evil.example")).find("Origin"),
            std::string::npos);
  EXPECT_NE(guard().check("GET", kGood, "127.0.0.1:8080", std::string_view("null")), "");
  EXPECT_NE(guard().check("GET", kGood, "127.0.0.1:8080", std::string_view("https://127.0.0.1:8080")), "");
}

TEST(HttpGuard, OnlyGet) {
  EXPECT_NE(guard().check("POST", kGood, "127.0.0.1:8080", std::nullopt), "");
  EXPECT_NE(guard().check("PUT", kGood, "127.0.0.1:8080", std::nullopt), "");
}

TEST(HttpGuard, HostNamesOfALoopbackAndAnotherAddress) {
  EXPECT_EQ(host_names("127.0.0.1", 5), (std::vector<std::string>{"127.0.0.1:5", "localhost:5", "[::1]:5"}));
  EXPECT_EQ(host_names("192.0.2.7", 80), (std::vector<std::string>{"192.0.2.7:80"}));
}

TEST(HttpGuard, TokensAreRandomHex) {
  std::set<std::string> seen;
  for (int i = 0; i < 100; ++i) {
    const std::string t = random_token();
    ASSERT_EQ(t.size(), 32U);
    EXPECT_EQ(t.find_first_not_of("0123456789abcdef"), std::string::npos);
    seen.insert(t);
  }
  EXPECT_EQ(seen.size(), 100U);
}

TEST(HttpGuard, QueryValues) {
  EXPECT_EQ(query_value("/x?a=1&token=T&b", "token"), "T");
  EXPECT_EQ(query_value("/x?token", "token"), "");
  EXPECT_FALSE(query_value("/x", "token"));
  EXPECT_FALSE(query_value("/x?tok=1", "token"));
}

}  // namespace
