#include "server/daemon_flags.h"

#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <fstream>
#include <sstream>

namespace groomlight::server {
namespace {

Status Check(const std::string& text) {
    CLI::App app;
    DaemonFlags flags;
    AddDaemonFlags(app, flags);
    std::istringstream in(text);
    return CheckConfigKeys(app, in, "daemon.ini");
}

TEST(DaemonFlags, ConfigKeysAreCheckedByName) {
    EXPECT_TRUE(Check("# a comment\n; another\n[default]\nlisten = 127.0.0.1:0\n\nmax-streams=4\n").ok());
    Status typo = Check("listen = 127.0.0.1:0\nstate_dir = /tmp/x\n");
    EXPECT_EQ(typo.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(typo.message().find("daemon.ini line 2: unknown key 'state_dir' (did you mean 'state-dir'?)"),
              std::string::npos)
        << typo;
    EXPECT_NE(Check("max-queud-jobs = 3\n").message().find("did you mean 'max-queued-jobs'"), std::string::npos);
    Status unknown = Check("colour = blue\n");
    EXPECT_NE(unknown.message().find("line 1: unknown key 'colour'"), std::string::npos) << unknown;
    EXPECT_EQ(unknown.message().find("did you mean"), std::string::npos) << "nothing close to suggest";
    EXPECT_NE(Check("just words\n").message().find("line 1: expected 'key = value'"), std::string::npos);
}

TEST(DaemonFlags, ConfigFileArgumentInBothSpellings) {
    const char* a[] = {"groomlightd", "--listen", "x", "--config", "d.ini"};
    EXPECT_EQ(ConfigFileArgument(5, a), "d.ini");
    const char* b[] = {"groomlightd", "--config=e.ini"};
    EXPECT_EQ(ConfigFileArgument(2, b), "e.ini");
    const char* c[] = {"groomlightd", "--config"};
    EXPECT_EQ(ConfigFileArgument(2, c), "");
}

// The example an operator copies documents every flag, and its active keys parse.
TEST(DaemonFlags, TheExampleConfigDocumentsEveryFlagAndParses) {
    std::ifstream in(GROOMLIGHT_SOURCE_DIR "/deploy/daemon.ini.example");
    ASSERT_TRUE(in) << "deploy/daemon.ini.example";
    std::stringstream text;
    text << in.rdbuf();
    CLI::App app;
    DaemonFlags flags;
    AddDaemonFlags(app, flags);
    for (const CLI::Option* o : app.get_options())
        for (const std::string& name : o->get_lnames()) {
            if (name == "help" || name == "version" || name == "config") continue;
            const bool active = text.str().find("\n" + name + " =") != std::string::npos;
            const bool commented = text.str().find("\n# " + name + " =") != std::string::npos;
            EXPECT_TRUE(active || commented) << name << " is not in the example";
        }
    std::istringstream keys(text.str());
    EXPECT_TRUE(CheckConfigKeys(app, keys, "daemon.ini.example").ok());
    app.get_option("--state-dir")->required(false);  // the unit passes it on the command line
    std::istringstream parse(text.str());
    EXPECT_NO_THROW(app.parse_from_stream(parse));
    EXPECT_EQ(flags.listen, "0.0.0.0:50151");
    EXPECT_EQ(flags.log_level, "info");
}

}  // namespace
}  // namespace groomlight::server
