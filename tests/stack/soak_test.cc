// The stack under steady mixed traffic for minutes (ctest label "soak", run
// by `scripts/test --soak`, not by every CI run): robots' Predicts and
// caregivers' feedback at fixed rates, each piece of feedback retraining a
// model, and feedback-ingest restarted halfway. Every 5 s it samples each
// service's resident memory and open descriptors and the Predict latency
// of the interval, writes them to soak.csv (and soak.png with gnuplot) in
// $TAACO_SOAK_OUT or the test's temporary folder, and fails if memory or
// descriptors grow past bounds once warm, if Predicts fail outside the
// restart, or if any acknowledged feedback is missing at the end.
// $TAACO_SOAK_SECONDS sets the length (default 300).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/data_dir.h"
#include "gtest/gtest.h"
#include "tests/stack/stack_test_support.h"

namespace taaco {
namespace {

using ::taaco::testing::Clients;
using ::taaco::testing::TaacoStack;
using Service = TaacoStack::Service;
using Clock = std::chrono::steady_clock;

constexpr int kUsers = 12;
constexpr auto kPredictEvery = std::chrono::milliseconds(25);    // 40 /s
constexpr auto kFeedbackEvery = std::chrono::milliseconds(400);  // 2.5 /s
constexpr auto kSampleEvery = std::chrono::seconds(5);
// Growth allowed once warm (the peaks of a minute compared), per service.
constexpr double kMemoryGrowthMiB = 40;
constexpr int kDescriptorGrowth = 16;

int OpenDescriptors(pid_t pid) {
  std::error_code error;
  int count = 0;
  for (auto it = std::filesystem::directory_iterator(
           absl::StrCat("/proc/", pid, "/fd"), error);
       !error && it != std::filesystem::directory_iterator(); ++it) {
    ++count;
  }
  return count;
}

int SoakSeconds() {
  int seconds = 300;
  if (const char* value = std::getenv("TAACO_SOAK_SECONDS")) {
    (void)absl::SimpleAtoi(value, &seconds);
  }
  return std::max(seconds, 60);
}

std::string OutputDir() {
  if (const char* dir = std::getenv("TAACO_SOAK_OUT")) return dir;
  return ::testing::TempDir();
}

struct Sample {
  double seconds = 0;
  std::array<double, 3> rss_mib{};
  std::array<int, 3> descriptors{};
  double p50_ms = 0;
  double p99_ms = 0;
  int predicts = 0;
  int predict_failures = 0;
  int acknowledged = 0;
};

class LatencyWindow {
 public:
  void Add(double ms) {
    std::lock_guard<std::mutex> lock(mutex_);
    values_.push_back(ms);
  }
  // p50 and p99 of what was added since the last call, and how many.
  std::tuple<double, double, int> Take() {
    std::vector<double> values;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      values.swap(values_);
    }
    if (values.empty()) return {0, 0, 0};
    std::sort(values.begin(), values.end());
    auto at = [&](double q) {
      return values[std::min(values.size() - 1,
                             static_cast<size_t>(q * values.size()))];
    };
    return {at(0.5), at(0.99), static_cast<int>(values.size())};
  }

 private:
  std::mutex mutex_;
  std::vector<double> values_;
};

TEST(SoakTest, SteadyTrafficWithARestartGrowsNothingAndLosesNothing) {
  const int total_seconds = SoakSeconds();
  TaacoStack::Options options;
  options.data_dir = ResolveDataDir("");
  options.feedback_flags = {"--retrain_quiet_ms=200"};
  options.personalization_flags = {"--config_overrides=max_epochs=30"};
  absl::StatusOr<std::unique_ptr<TaacoStack>> started =
      TaacoStack::Start(options);
  ASSERT_TRUE(started.ok()) << started.status();
  TaacoStack& stack = **started;
  Clients clients(stack);
  std::vector<std::string> users;
  for (int u = 0; u < kUsers; ++u) {
    users.push_back(absl::StrCat("soak-user-", u));
    testing::TrainedUser(clients, users.back());
  }

  const Clock::time_point start = Clock::now();
  const Clock::time_point end = start + std::chrono::seconds(total_seconds);
  const Clock::time_point restart_at = start + (end - start) / 2;
  std::atomic<bool> restarting{false};
  std::atomic<int> predict_failures{0}, predicts_outside_restart_failed{0};
  std::atomic<int> acknowledged_count{0};
  LatencyWindow latency;
  std::mutex acknowledged_mutex;
  std::map<std::string, std::set<std::string>> acknowledged;  // user -> ids

  std::thread robots([&] {
    Clock::time_point next = Clock::now();
    for (int i = 0; Clock::now() < end; ++i) {
      std::this_thread::sleep_until(next);
      next += kPredictEvery;
      v1::PredictRequest request = testing::SmallPredict(users[i % kUsers]);
      v1::PredictResponse response;
      const Clock::time_point sent = Clock::now();
      const grpc::Status status =
          testing::Predict(*clients.personalization, request, &response);
      latency.Add(std::chrono::duration<double, std::milli>(Clock::now() - sent)
                      .count());
      if (!status.ok()) {
        ++predict_failures;
        if (!restarting.load()) ++predicts_outside_restart_failed;
      }
    }
  });
  std::thread caregivers([&] {
    Clock::time_point next = Clock::now();
    for (int i = 0; Clock::now() < end; ++i) {
      std::this_thread::sleep_until(next);
      next += kFeedbackEvery;
      const std::string& user = users[i % kUsers];
      v1::SubmitFeedbackRequest request = testing::SmallTask(
          user, 100 + i,
          i % 3 == 0 ? v1::ADAPTATION_NO_ACTION : v1::ADAPTATION_DO_NOW);
      request.set_client_request_id(absl::StrCat("soak-", i));
      // A caregiver's app retries until it is told the feedback is stored.
      for (int attempt = 0;
           attempt < 100 && Clock::now() < end + std::chrono::seconds(30);
           ++attempt) {
        v1::SubmitFeedbackResponse response;
        if (testing::Submit(*clients.feedback, request, &response).ok()) {
          std::lock_guard<std::mutex> lock(acknowledged_mutex);
          acknowledged[user].insert(response.feedback_id());
          ++acknowledged_count;
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
    }
  });

  std::vector<Sample> samples;
  constexpr Service kServices[] = {Service::kScoring, Service::kPersonalization,
                                   Service::kFeedback};
  bool restarted = false;
  double restarted_at_seconds = 0;
  for (Clock::time_point next = start + kSampleEvery; next <= end;
       next += kSampleEvery) {
    std::this_thread::sleep_until(next);
    if (!restarted && Clock::now() >= restart_at) {
      restarting = true;
      ASSERT_TRUE(stack.Restart(Service::kFeedback).ok());
      restarted = true;
      restarted_at_seconds =
          std::chrono::duration<double>(Clock::now() - start).count();
      restarting = false;
    }
    Sample sample;
    sample.seconds =
        std::chrono::duration<double>(Clock::now() - start).count();
    for (int s = 0; s < 3; ++s) {
      const pid_t pid = stack.pid(kServices[s]);
      sample.rss_mib[s] = testing::ResidentBytes(pid) / double(1 << 20);
      sample.descriptors[s] = OpenDescriptors(pid);
    }
    std::tie(sample.p50_ms, sample.p99_ms, sample.predicts) = latency.Take();
    sample.predict_failures = predict_failures.exchange(0);
    sample.acknowledged = acknowledged_count.load();
    samples.push_back(sample);
  }
  robots.join();
  caregivers.join();

  const std::string dir = OutputDir();
  const std::string csv = dir + "/soak.csv";
  {
    std::ofstream out(csv);
    out << "seconds,scoring_rss_mib,personalization_rss_mib,feedback_rss_mib,"
           "scoring_fds,personalization_fds,feedback_fds,predict_p50_ms,"
           "predict_p99_ms,predicts,predict_failures,acknowledged\n";
    for (const Sample& s : samples) {
      out << absl::StrFormat(
          "%.1f,%.1f,%.1f,%.1f,%d,%d,%d,%.2f,%.2f,%d,%d,%d\n", s.seconds,
          s.rss_mib[0], s.rss_mib[1], s.rss_mib[2], s.descriptors[0],
          s.descriptors[1], s.descriptors[2], s.p50_ms, s.p99_ms, s.predicts,
          s.predict_failures, s.acknowledged);
    }
  }
  std::cout << "soak: " << samples.size() << " samples in " << csv
            << "; feedback-ingest restarted at " << restarted_at_seconds
            << " s\n";
  if (std::system("command -v gnuplot >/dev/null 2>&1") == 0) {
    const std::string script = absl::StrCat(
        "set terminal png size 1000,700; set output '", dir,
        "/soak.png'; set datafile separator ','; set key outside bottom;"
        " set multiplot layout 3,1 title 'Soak: 40 Predict/s, 2.5 feedback/s,"
        " feedback-ingest restarted at ",
        static_cast<int>(restarted_at_seconds),
        " s';"
        " set yrange [0:*]; set ylabel 'resident MiB'; plot '",
        csv,
        "' using 1:2 with lines title 'concept-scoring', '' using 1:3 with "
        "lines title 'personalization', '' using 1:4 with lines title "
        "'feedback-ingest';"
        " set ylabel 'open descriptors'; plot '",
        csv,
        "' using 1:5 with lines title 'concept-scoring', '' using 1:6 with "
        "lines title 'personalization', '' using 1:7 with lines title "
        "'feedback-ingest';"
        " set ylabel 'Predict ms'; set xlabel 'seconds'; plot '",
        csv,
        "' using 1:8 with lines title 'p50', '' using 1:9 with lines title "
        "'p99'; unset multiplot");
    std::ofstream(dir + "/soak.gnuplot") << script << "\n";
    EXPECT_EQ(
        std::system(absl::StrCat("gnuplot '", dir, "/soak.gnuplot'").c_str()),
        0);
  }

  // Growth once warm, as the peaks of a minute: the first minute after
  // the first (or, for feedback-ingest's second process, after the
  // restart) against the last minute of the same process. Training makes
  // memory saw up and down by tens of MB; its peaks must not climb.
  ASSERT_GE(samples.size(), 12u);
  auto peak = [&](int service, double from, double to) {
    double rss = 0;
    int fds = 0;
    for (const Sample& s : samples) {
      if (s.seconds < from || s.seconds >= to) continue;
      rss = std::max(rss, s.rss_mib[service]);
      fds = std::max(fds, s.descriptors[service]);
    }
    return std::make_pair(rss, fds);
  };
  const double last = samples.back().seconds + 1;
  for (int s = 0; s < 2; ++s) {
    const auto [warm_rss, warm_fds] = peak(s, 60, 120);
    const auto [end_rss, end_fds] = peak(s, last - 60, last);
    EXPECT_LT(end_rss - warm_rss, kMemoryGrowthMiB) << "service " << s;
    EXPECT_LE(end_fds - warm_fds, kDescriptorGrowth) << "service " << s;
  }
  if (restarted_at_seconds + 120 < last) {
    const auto [warm_rss, warm_fds] =
        peak(2, restarted_at_seconds + 30, restarted_at_seconds + 90);
    const auto [end_rss, end_fds] = peak(2, last - 60, last);
    EXPECT_LT(end_rss - warm_rss, kMemoryGrowthMiB);
    EXPECT_LE(end_fds - warm_fds, kDescriptorGrowth);
  }
  const auto [first_rss, first_fds] = peak(2, 60, 120);
  const auto [before_restart_rss, before_restart_fds] =
      peak(2, restarted_at_seconds - 60, restarted_at_seconds);
  EXPECT_LT(before_restart_rss - first_rss, kMemoryGrowthMiB);
  EXPECT_LE(before_restart_fds - first_fds, kDescriptorGrowth);
  // Predicts depend on personalization only, which kept running.
  EXPECT_EQ(predicts_outside_restart_failed.load(), 0);

  // Nothing acknowledged is missing, the restart notwithstanding.
  int checked = 0;
  for (const auto& [user, ids] : acknowledged) {
    absl::StatusOr<std::vector<v1::Feedback>> stored =
        testing::ListUserFeedback(*clients.feedback, user);
    ASSERT_TRUE(stored.ok()) << stored.status();
    std::set<std::string> present;
    for (const v1::Feedback& record : *stored) {
      present.insert(record.feedback_id());
    }
    for (const std::string& id : ids) {
      EXPECT_TRUE(present.contains(id)) << user << " lost " << id;
      ++checked;
    }
  }
  std::cout << "soak: " << checked << " acknowledged feedback records, all "
            << "stored\n";
  EXPECT_GT(checked, total_seconds);  // 2.5 a second
}

}  // namespace
}  // namespace taaco
