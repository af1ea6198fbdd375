// Runs `taaco-eval` as a user does: `--quick` must give the ordering the
// paper reports (the model beats the rule-based baseline, oracle
// commonsense beats the model), the fold flags the split they name, and
// taaco_active measures the settled model.
// Uses the public dataset.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>
#include <string>
#include <utility>

#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace {

// taaco-eval on personaA (prior from personaB) with `flags`; its JSON.
nlohmann::json RunOnPersonaA(const char* bin_dir, const char* dir,
                             const std::string& flags) {
  const std::string json_path = std::string(dir) + "/report.json";
  const std::string command =
      std::string(bin_dir) +
      "/taaco-eval --personas=personaA --prior_personas=personaB " + flags +
      " --json_out=" + json_path + " > /dev/null 2>&1";
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  std::ifstream in(json_path);
  return nlohmann::json::parse(in);
}

TEST(EvalQuick, TaacoBeatsRulesAndOracleBeatsTaaco) {
  const char* bin_dir = std::getenv("TAACO_BIN_DIR");
  ASSERT_NE(bin_dir, nullptr);
  char dir[] = "/tmp/taaco-eval-XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string json_path = std::string(dir) + "/quick.json";
  const std::string plots = std::string(dir) + "/plots";
  const std::string command = std::string(bin_dir) +
                              "/taaco-eval --quick --json_out=" + json_path +
                              " --plots_dir=" + plots + " > " + dir +
                              "/table.md 2> " + dir + "/progress.txt";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;

  std::ifstream in(json_path);
  const nlohmann::json report = nlohmann::json::parse(in);
  const auto& summary = report.at("summary");
  const double taaco = summary.at("taaco").at("40").at("accuracy");
  const double oracle = summary.at("oracle").at("40").at("accuracy");
  const double rules = summary.at("rule_based").at("40").at("accuracy");
  EXPECT_GT(taaco, rules);
  EXPECT_GT(oracle, taaco);
  EXPECT_GT(summary.at("taaco").at("40").at("datapoints").get<int>(), 30);
  ASSERT_EQ(report.at("runs").size(), 6u);  // 2 personas x 3 conditions
  for (const auto& run : report.at("runs")) {
    EXPECT_EQ(run.at("N"), 40);
    EXPECT_GE(run.at("accuracy").get<double>(), 0.0);
    EXPECT_TRUE(run.at("errors").contains("performed_prohibited_task"));
  }

  std::ifstream table(std::string(dir) + "/table.md");
  const std::string text((std::istreambuf_iterator<char>(table)), {});
  EXPECT_NE(text.find("| taaco |"), std::string::npos);
  EXPECT_NE(text.find("| rule_based |"), std::string::npos);
  for (const char* png : {"/accuracy_vs_n.png", "/errors_at_n.png"}) {
    std::ifstream image(plots + png, std::ios::binary);
    char magic[4] = {};
    image.read(magic, 4);
    EXPECT_EQ(std::string(magic + 1, 3), "PNG") << png;
  }
  std::system((std::string("rm -rf ") + dir).c_str());
}

// --folds=3 alone is the paper's authors' split, tasks[k::3], every fold
// run; --split with --folds runs the first folds of a split.
TEST(EvalQuick, FoldsAloneSplitsIntoThatManyAndRunsThemAll) {
  const char* bin_dir = std::getenv("TAACO_BIN_DIR");
  ASSERT_NE(bin_dir, nullptr);
  char dir[] = "/tmp/taaco-eval-XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  auto run = [&](const std::string& flags) {
    return RunOnPersonaA(
        bin_dir, dir,
        "--conditions=rule_based --train_sizes=10 --seeds=1 " + flags);
  };
  const nlohmann::json authors = run("--folds=3");
  EXPECT_EQ(authors.at("split"), 3);
  std::set<int> folds;
  for (const auto& entry : authors.at("runs")) {
    folds.insert(entry.at("fold").get<int>());
  }
  EXPECT_EQ(folds, (std::set<int>{0, 1, 2}));

  const nlohmann::json first = run("--split=5 --folds=1");
  EXPECT_EQ(first.at("split"), 5);
  ASSERT_EQ(first.at("runs").size(), 1u);
  EXPECT_EQ(first.at("runs")[0].at("fold"), 0);
  std::system((std::string("rm -rf ") + dir).c_str());
}

// taaco_active's settled model in pool order is taaco_prior's first N,
// trained the same way: identical figures, so that the difference between
// the conditions is the pick alone. The last warm retrain's differs.
TEST(EvalQuick, ActiveSettledInPoolOrderIsThePriorsFirstN) {
  const char* bin_dir = std::getenv("TAACO_BIN_DIR");
  ASSERT_NE(bin_dir, nullptr);
  char dir[] = "/tmp/taaco-eval-XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  auto run = [&](const std::string& flags) {
    return RunOnPersonaA(bin_dir, dir,
                         "--split=5 --folds=1 --seeds=1 --train_sizes=6 "
                         "--active_strategy=first " +
                             flags);
  };
  auto figures = [](const nlohmann::json& report, const std::string& name) {
    const auto& at_n = report.at("summary").at(name).at("6");
    return std::make_pair(at_n.at("accuracy").get<double>(),
                          at_n.at("explanation_accuracy").get<double>());
  };
  const nlohmann::json settled =
      run("--conditions=taaco_prior,taaco_active --active_settle");
  EXPECT_EQ(settled.at("active_settle"), true);
  EXPECT_EQ(figures(settled, "taaco_active"), figures(settled, "taaco_prior"));

  // Six 15-epoch warm retrains are not one 100-epoch training.
  const nlohmann::json warm =
      run("--conditions=taaco_active --active_settle=false");
  EXPECT_EQ(warm.at("active_settle"), false);
  EXPECT_NE(figures(warm, "taaco_active"), figures(settled, "taaco_prior"));
  std::system((std::string("rm -rf ") + dir).c_str());
}

}  // namespace
