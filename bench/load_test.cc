// taaco-load: end-to-end load on the three service binaries over loopback
// gRPC, with an async client (bounded by time and by count):
//  1. Predict for 1,000 users whose models are resident (warm caches), at
//     concurrency 1, 8 and 64: p50/p99 latency and throughput, closed-loop
//     and at fixed offered rates (open loop, --paced_rates); repeated
//     (--repetitions), with how many repetitions met the p99 target; each
//     caller on a connection of its own unless --predict_connections says
//     otherwise;
//  2. the same levels once per --security mode (TLS with a robot's token
//     per call, as deployed, and plaintext without tokens, personalization
//     restarted in between), and the cost of security at concurrency 8;
//  3. Predict at concurrency 8 with personalization's decision journal on
//     and off (--journal_rounds alternations, restarting personalization):
//     the throughput ratio, the decisions written per second, and the bytes
//     each stored decision takes;
//  4. SubmitFeedback at concurrency 64: acknowledged submissions per second,
//     then how many retrainings the burst caused per user (debouncing).
// The users' models are one personaA model (trained here by the core
// library) stored for every user, so set-up takes seconds, not hours.
#include <sys/prctl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "common/api/proto_conversion.h"
#include "common/client/channel_security.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/storage/sql_database.h"
#include "common/testing/taaco_stack.h"
#include "common/util/allocator_tuning.h"
#include "common/util/data_dir.h"
#include "common/util/file_contents.h"
#include "grpcpp/grpcpp.h"
#include "services/personalization/model_store.h"
#include "taaco/v1/feedback_ingest.grpc.pb.h"
#include "taaco/v1/personalization.grpc.pb.h"

ABSL_FLAG(std::string, data_dir, "", "TAACo dataset");
ABSL_FLAG(int, users, 1000, "Users with a resident model");
ABSL_FLAG(double, seconds_per_level, 5, "Measuring time per concurrency level");
ABSL_FLAG(int, max_requests_per_level, 100000,
          "Upper bound of calls per level");
ABSL_FLAG(std::vector<std::string>, concurrency,
          std::vector<std::string>({"1", "8", "64"}),
          "Predict concurrency levels");
ABSL_FLAG(std::string, latencies_out, "",
          "If set, each level's per-call latencies (ms) go to "
          "<prefix><concurrency>-<arrivals>.txt");
ABSL_FLAG(double, feedback_seconds, 5, "Length of the feedback phase");
ABSL_FLAG(int, feedback_users, 8,
          "Users receiving feedback in the feedback phase");
ABSL_FLAG(int, settle_seconds, 600,
          "How long to wait for retraining to finish");
ABSL_FLAG(int, feedback_train_epochs, 10,
          "Epochs of the retrainings the feedback phase causes");
ABSL_FLAG(std::vector<std::string>, paced_rates,
          std::vector<std::string>({"2000"}),
          "Offered Predict rates (calls/s) of the open-loop table: calls "
          "arrive at random (Poisson) times at this mean rate, at most "
          "<concurrency> in flight; empty for none");
ABSL_FLAG(int, predict_connections, 0,
          "TCP connections the Predict callers use: 0 gives each of them its "
          "own, as robots on their own machines would have (caller i of a "
          "level uses connection i); N makes the callers share N (1: one "
          "robot with all the calls in flight)");
ABSL_FLAG(int, repetitions, 1,
          "How many times the Predict levels run, one after another against "
          "the same services; with more than one, a summary follows: per "
          "row, how many repetitions met --target_p99_ms and the percentiles "
          "of all their calls together");
ABSL_FLAG(double, target_p99_ms, 2.0,
          "The p99 latency the repetition summary counts runs against");
ABSL_FLAG(std::vector<std::string>, security,
          std::vector<std::string>({"tls_tokens", "plaintext"}),
          "Security of personalization's port for the Predict levels, one "
          "run of the levels each: tls_tokens (TLS, a robot token per user "
          "on every call) or plaintext (no TLS, no tokens)");

ABSL_FLAG(std::string, scratch_dir, "/tmp",
          "Where the services' databases are made (in a new directory, "
          "removed at the end): /dev/shm measures without a disk");
ABSL_FLAG(int, journal_rounds, 3,
          "Rounds of the decision journal comparison (each measures "
          "concurrency 8 with the journal on and off, odd rounds on first, "
          "even rounds off first); 0 skips it");

namespace taaco {
namespace {

volatile uint64_t calibration_sink;  // keeps the calibration loop

// Calls in flight while every user's model is loaded before the levels.
constexpr int kWarmUpConcurrency = 8;

using testing::TaacoStack;
using Service = TaacoStack::Service;

// CPU time (user + system, all threads) a process has used so far, from
// /proc/<pid>/stat; -1 if it cannot be read.
double ProcessCpuSeconds(pid_t pid) {
  std::ifstream stat(absl::StrCat("/proc/", pid, "/stat"));
  std::string text((std::istreambuf_iterator<char>(stat)),
                   std::istreambuf_iterator<char>());
  // Fields after the command name, which is in parentheses and may hold
  // spaces: state is field 3, utime and stime are fields 14 and 15.
  const size_t close = text.rfind(')');
  if (close == std::string::npos) return -1;
  std::istringstream fields(text.substr(close + 2));
  std::string field;
  double ticks = 0;
  for (int i = 3; i <= 15 && fields >> field; ++i) {
    if (i >= 14) ticks += std::stod(field);
  }
  return ticks / sysconf(_SC_CLK_TCK);
}

double SelfCpuSeconds() {
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  auto seconds = [](const timeval& t) { return t.tv_sec + t.tv_usec * 1e-6; };
  return seconds(usage.ru_utime) + seconds(usage.ru_stime);
}

// Milliseconds a fixed single-threaded computation takes with the machine
// otherwise idle: how fast this VM's CPU runs in this run. It exercises the
// ALU alone, so contention for memory and caches on the host does not show.
double CalibrationMillis() {
  const absl::Time start = absl::Now();
  uint64_t x = 88172645463325252ull;
  for (int i = 0; i < 50'000'000; ++i) {  // xorshift: no memory traffic
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
  }
  calibration_sink = x;
  return absl::ToDoubleMilliseconds(absl::Now() - start);
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t index = std::min(
      values.size() - 1, static_cast<size_t>(p * (values.size() - 1) + 0.5));
  return values[index];
}

// One row of the Predict table over all repetitions.
struct RowSummary {
  std::string label;  // the row's first two cells
  std::vector<double> p99_ms, throughputs;
  std::vector<double> all_latencies_ms;
  int failures = 0;
};

// Per row: how many repetitions met the target, the spread of their p99s,
// and the percentiles of all their calls taken together (each repetition
// is a sample of the machine's moods; the pooled percentiles are what a
// caller saw over the whole time).
void PrintRepetitionSummary(const std::vector<RowSummary>& summaries) {
  const double target = absl::GetFlag(FLAGS_target_p99_ms);
  std::printf(
      "\nOver %d repetitions (target p99 <= %.2f ms)\n"
      "| concurrency | arrivals | repetitions meeting "
      "the target | p99 min / median / max ms | all calls p50 / p99 / p99.9 "
      "ms | throughput min / max /s | failures |\n"
      "|---|---|---|---|---|---|---|\n",
      absl::GetFlag(FLAGS_repetitions), target);
  for (const RowSummary& summary : summaries) {
    const int met = static_cast<int>(
        std::count_if(summary.p99_ms.begin(), summary.p99_ms.end(),
                      [target](double p99) { return p99 <= target; }));
    std::printf(
        "%s | %d of %zu | %.3f / %.3f / %.3f | %.3f / %.3f / %.3f | %.0f / "
        "%.0f | %d |\n",
        summary.label.c_str(), met, summary.p99_ms.size(),
        Percentile(summary.p99_ms, 0), Percentile(summary.p99_ms, 0.5),
        Percentile(summary.p99_ms, 1),
        Percentile(summary.all_latencies_ms, 0.5),
        Percentile(summary.all_latencies_ms, 0.99),
        Percentile(summary.all_latencies_ms, 0.999),
        Percentile(summary.throughputs, 0), Percentile(summary.throughputs, 1),
        summary.failures);
  }
  std::fflush(stdout);
}

// One level's outcome: latencies (ms) of successful calls, failures, and
// how many calls found every slot busy when they arrived (paced levels).
struct LevelResult {
  std::vector<double> latencies_ms;
  int failures = 0;
  int waited_for_slot = 0;
  double seconds = 0;
  std::string first_error;
};

template <typename Response>
struct PendingCall {
  int slot = 0;  // which of the `concurrency` callers made it
  grpc::ClientContext context;
  Response response;
  grpc::Status status;
  std::unique_ptr<grpc::ClientAsyncResponseReader<Response>> reader;
  absl::Time start;
};

// Issues calls until time or count runs out, never more than `concurrency`
// in flight; `issue` starts call number i of caller `slot` (0 to
// concurrency - 1, each with at most one call in flight) with the given tag
// on the queue.
// With `rate_per_second` 0 the loop is closed: each completion starts the
// next call at once. Otherwise calls arrive at Poisson times of that mean
// rate (seeded, so runs are comparable), and a call arriving while every
// slot is busy waits for one. Its latency counts from its arrival, not from
// when it was sent, so that a slow server cannot hide its backlog by
// delaying the client (coordinated omission).
template <typename Response, typename Issue>
LevelResult RunLevel(int concurrency, double seconds, int max_calls,
                     double rate_per_second, Issue issue) {
  grpc::CompletionQueue queue;
  LevelResult result;
  const absl::Time start = absl::Now();
  const absl::Time stop = start + absl::Seconds(seconds);
  int issued = 0, in_flight = 0;
  std::vector<int> free_slots;  // callers without a call in flight
  for (int slot = concurrency - 1; slot >= 0; --slot) {
    free_slots.push_back(slot);
  }
  auto launch = [&](absl::Time arrival) {
    auto* call = new PendingCall<Response>();
    call->slot = free_slots.back();
    free_slots.pop_back();
    call->start = arrival;
    call->context.set_deadline(std::chrono::system_clock::now() +
                               std::chrono::seconds(30));
    call->reader = issue(issued++, call->slot, &call->context, &queue);
    call->reader->StartCall();
    call->reader->Finish(&call->response, &call->status, call);
    ++in_flight;
  };
  auto record = [&](PendingCall<Response>* call) {
    --in_flight;
    free_slots.push_back(call->slot);
    if (call->status.ok()) {
      result.latencies_ms.push_back(
          absl::ToDoubleMilliseconds(absl::Now() - call->start));
    } else if (result.failures++ == 0) {
      result.first_error = call->status.error_message();
    }
    delete call;
  };
  void* tag;
  bool ok;
  if (rate_per_second <= 0) {
    for (int i = 0; i < concurrency; ++i) launch(absl::Now());
    while (in_flight > 0 && queue.Next(&tag, &ok)) {
      record(static_cast<PendingCall<Response>*>(tag));
      if (absl::Now() < stop && issued < max_calls) launch(absl::Now());
    }
  } else {
    // A thread of its own sleeps until each arrival: a completion queue's
    // timed wait wakes at millisecond granularity, which would add up to a
    // millisecond to every call. The lock guards the calls' bookkeeping.
    absl::Mutex mutex;
    std::deque<absl::Time> waiting;  // arrivals that found no free slot
    bool arrivals_done = false;
    auto launch_waiting = [&] {
      while (!waiting.empty() && in_flight < concurrency) {
        launch(waiting.front());
        waiting.pop_front();
      }
    };
    std::thread pacer([&] {
      prctl(PR_SET_TIMERSLACK, 1);  // wake on time, not up to 50 us late
      std::mt19937_64 random(20261216);
      std::exponential_distribution<double> gap_seconds(rate_per_second);
      absl::Time next_arrival = start;
      for (int arrived = 0; next_arrival < stop && arrived < max_calls;
           ++arrived) {
        absl::SleepFor(next_arrival - absl::Now());
        absl::MutexLock lock(&mutex);
        if (in_flight + static_cast<int>(waiting.size()) >= concurrency) {
          ++result.waited_for_slot;
        }
        waiting.push_back(next_arrival);
        launch_waiting();
        next_arrival += absl::Seconds(gap_seconds(random));
      }
      absl::MutexLock lock(&mutex);
      arrivals_done = true;
    });
    while (true) {
      {
        absl::MutexLock lock(&mutex);
        if (arrivals_done && in_flight == 0 && waiting.empty()) break;
      }
      // The timeout only bounds how late the end of the arrivals is noticed.
      const grpc::CompletionQueue::NextStatus next = queue.AsyncNext(
          &tag, &ok,
          std::chrono::system_clock::now() + std::chrono::milliseconds(20));
      if (next == grpc::CompletionQueue::SHUTDOWN) break;
      if (next == grpc::CompletionQueue::GOT_EVENT) {
        absl::MutexLock lock(&mutex);
        record(static_cast<PendingCall<Response>*>(tag));
        launch_waiting();
      }
    }
    pacer.join();
  }
  result.seconds = absl::ToDoubleSeconds(absl::Now() - start);
  queue.Shutdown();
  while (queue.Next(&tag, &ok)) {
  }
  return result;
}

int Run() {
  TuneAllocatorForTraining();
  // As in the services (ServiceHost): Debian's Abseil checks every lock for
  // deadlock cycles, which gRPC's locks pay for on each call (~4 % of this
  // client's CPU in a profile).
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  const std::string data_dir = ResolveDataDir(absl::GetFlag(FLAGS_data_dir));
  TaacoDataset dataset(data_dir);
  const Vocabulary vocabulary = *dataset.LoadPersonaVocabulary("personaA");
  const std::vector<TaskFeedback> tasks =
      *dataset.LoadPersonaFeedback("personaA");
  const std::vector<TaskFeedback> train(tasks.begin(), tasks.begin() + 40);
  const std::vector<TaskFeedback> test(tasks.begin() + 40, tasks.end());

  std::printf(
      "set-up: training one personaA model (core library) for %d users\n",
      absl::GetFlag(FLAGS_users));
  const HashedNgramEmbedder embedder;
  std::unique_ptr<ModelTrainer> model =
      *ModelTrainer::Create(ModelConfig::Default(), vocabulary, embedder);
  if (!model
           ->Train(*ExpandForTraining(train, vocabulary),
                   *dataset.LoadScoreTable())
           .ok()) {
    return 1;
  }
  std::string pattern =
      absl::StrCat(absl::GetFlag(FLAGS_scratch_dir), "/taaco-load-XXXXXX");
  if (mkdtemp(pattern.data()) == nullptr) {
    std::perror("taaco-load: --scratch_dir");
    return 1;
  }
  const std::string root = pattern;
  const int users = absl::GetFlag(FLAGS_users);
  {
    std::filesystem::create_directories(root + "/personalization");
    std::unique_ptr<ModelStore> store = *ModelStore::Open(
        TaacoStack::DatabasePath(root, Service::kPersonalization));
    ModelRecord record;
    record.blob = model->Serialize();
    record.meta.feedback_count = 40;
    record.meta.config = ModelConfig::Default().ToString();
    for (int u = 0; u < users; ++u) {
      if (!store->Put(absl::StrCat("load-user-", u), record).ok()) return 1;
    }
  }
  TaacoStack::Options options;
  options.root = root;
  options.data_dir = data_dir;
  options.import_scores = data_dir + "/concept_scores";
  // Retraining behind the feedback burst is measured for how often it runs
  // (debouncing), not for model quality: short trainings keep the run short.
  options.personalization_flags = {
      absl::StrCat("--max_resident_models=", std::max(2000, users)),
      absl::StrCat("--config_overrides=max_epochs=",
                   absl::GetFlag(FLAGS_feedback_train_epochs))};
  absl::StatusOr<std::unique_ptr<TaacoStack>> stack =
      TaacoStack::Start(options);
  if (!stack.ok()) {
    std::fprintf(stderr, "%s\n", stack.status().ToString().c_str());
    return 1;
  }
  grpc::ChannelArguments client_args;
  // The operator's view (set-up and the feedback phase), as deployed.
  absl::StatusOr<std::string> operator_token =
      (*stack)->IssueToken("operator", "taaco-load", {});
  if (!operator_token.ok()) {
    std::fprintf(stderr, "%s\n", operator_token.status().ToString().c_str());
    return 1;
  }
  auto secure_channel = [&](Service service) {
    ChannelSecurityOptions security;
    security.tls_ca = (*stack)->ca_file();
    security.token = *operator_token;
    absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
        MakeChannelCredentials(security);
    return grpc::CreateCustomChannel((*stack)->address(service), *credentials,
                                     client_args);
  };
  // Each robot holds a token for its user; one is sent with every Predict.
  std::vector<std::string> robot_tokens(users);
  for (int u = 0; u < users; ++u) {
    absl::StatusOr<std::string> token = (*stack)->IssueToken(
        "robot", absl::StrCat("robot-", u), {absl::StrCat("load-user-", u)});
    if (!token.ok()) {
      std::fprintf(stderr, "%s\n", token.status().ToString().c_str());
      return 1;
    }
    robot_tokens[u] = "Bearer " + *token;
  }
  // Predict callers: by default one connection each (robots each have
  // their own), opened before each mode's levels. Channels with different
  // arguments never share a connection.
  int connections = absl::GetFlag(FLAGS_predict_connections);
  if (connections <= 0) {
    connections = kWarmUpConcurrency;
    for (const std::string& level : absl::GetFlag(FLAGS_concurrency)) {
      connections = std::max(connections, std::stoi(level));
    }
  }
  std::vector<std::unique_ptr<v1::Personalization::Stub>> predict_stubs;
  auto connect_predict_callers = [&]() -> absl::Status {
    predict_stubs.clear();
    std::shared_ptr<grpc::ChannelCredentials> credentials =
        grpc::InsecureChannelCredentials();
    if ((*stack)->secure(Service::kPersonalization)) {
      ChannelSecurityOptions security;
      security.tls_ca = (*stack)->ca_file();
      absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> tls =
          MakeChannelCredentials(security);
      if (!tls.ok()) return tls.status();
      credentials = *tls;
    }
    for (int c = 0; c < connections; ++c) {
      grpc::ChannelArguments args = client_args;
      args.SetInt("taaco.load_connection", c);
      std::shared_ptr<grpc::Channel> channel = grpc::CreateCustomChannel(
          (*stack)->address(Service::kPersonalization), credentials, args);
      if (!channel->WaitForConnected(std::chrono::system_clock::now() +
                                     std::chrono::seconds(10))) {
        return absl::UnavailableError(
            absl::StrCat("Predict connection ", c, " did not connect"));
      }
      predict_stubs.push_back(v1::Personalization::NewStub(channel));
    }
    return absl::OkStatus();
  };
  auto feedback =
      v1::FeedbackIngest::NewStub(secure_channel(Service::kFeedback));

  // Robot requests: held-out tasks in complete world states.
  const std::vector<Datapoint> situations =
      *ExpandForTesting(test, vocabulary, DefaultStateConflicts(), 11);
  std::vector<v1::PredictRequest> requests;
  for (const Datapoint& point : situations) {
    v1::PredictRequest request;
    *request.mutable_task() = TaskToProto(point.task);
    request.set_num_explanations(3);
    for (size_t s = 0; s < point.state.size(); ++s) {
      v1::StateVariable* variable = request.mutable_state()->add_variables();
      variable->set_name(vocabulary.state_variables[s]);
      variable->set_value(point.state[s] == StateValue::kTrue);
    }
    requests.push_back(std::move(request));
  }
  // Call i asks for situation i mod S of user 7919 i mod U; a ring of
  // ready-made requests keeps building them out of the measured loop (the
  // client shares the two cores with the server).
  constexpr int kRing = 8192;
  std::vector<v1::PredictRequest> ring(kRing);
  std::vector<const std::string*> ring_tokens(kRing);
  for (int i = 0; i < kRing; ++i) {
    ring[i] = requests[i % requests.size()];
    ring[i].set_user_id(absl::StrCat("load-user", "-", (i * 7919) % users));
    ring_tokens[i] = &robot_tokens[(i * 7919) % users];
  }
  bool send_tokens = true;
  auto issue_predict = [&](int i, int slot, grpc::ClientContext* context,
                           grpc::CompletionQueue* queue) {
    if (send_tokens) {
      context->AddMetadata("authorization", *ring_tokens[i % kRing]);
    }
    return predict_stubs[slot % predict_stubs.size()]->PrepareAsyncPredict(
        context, ring[i % kRing], queue);
  };
  std::vector<double> rates = {0};
  for (const std::string& rate : absl::GetFlag(FLAGS_paced_rates)) {
    rates.push_back(std::stod(rate));
  }
  const int repetitions = std::max(1, absl::GetFlag(FLAGS_repetitions));
  // One per row of a repetition's table, in order.
  std::vector<RowSummary> summaries;
  // Concurrency 8, closed loop, first repetition: one per security mode.
  struct ModeResult {
    std::string mode;
    double throughput = 0, p99_ms = 0;
  };
  std::vector<ModeResult> comparison;
  bool calibrated = false;
  for (const std::string& security_mode : absl::GetFlag(FLAGS_security)) {
    if (security_mode != "tls_tokens" && security_mode != "plaintext") {
      std::fprintf(stderr, "--security: unknown mode %s\n",
                   security_mode.c_str());
      return 1;
    }
    const bool secure = security_mode == "tls_tokens";
    if ((*stack)->secure(Service::kPersonalization) != secure) {
      (*stack)->set_secure(Service::kPersonalization, secure);
      if (absl::Status s = (*stack)->Restart(Service::kPersonalization);
          !s.ok()) {
        std::fprintf(stderr, "%s\n", s.ToString().c_str());
        return 1;
      }
    }
    send_tokens = secure;
    if (absl::Status s = connect_predict_callers(); !s.ok()) {
      std::fprintf(stderr, "%s\n", s.ToString().c_str());
      return 1;
    }
    // Warm-up: every user's model into the LRU, every task's scores cached.
    const absl::Time warm_start = absl::Now();
    LevelResult warm = RunLevel<v1::PredictResponse>(
        kWarmUpConcurrency, 600, std::max<int>(users, requests.size()) * 2, 0,
        issue_predict);
    std::printf(
        "warm-up: %zu predictions, %d failures%s, %.1f s (loads %d models from "
        "SQLite)\n",
        warm.latencies_ms.size(), warm.failures,
        warm.failures ? (" (" + warm.first_error + ")").c_str() : "",
        absl::ToDoubleSeconds(absl::Now() - warm_start), users);
    if (warm.failures > 0) return 1;
    if (!calibrated) {
      std::printf("calibration (fixed loop, idle machine): %.1f ms\n",
                  CalibrationMillis());
      calibrated = true;
    }
    std::fflush(stdout);  // progress shows while the levels run

    std::printf(
        "\nPredict end to end (gRPC loopback, %s, %d users resident, 3 "
        "explanations)\n",
        security_mode.c_str(), users);
    // Each concurrency level runs closed-loop (the most the server can answer
    // with that many calls in flight: latency there is mostly queueing, by
    // Little's law about concurrency / throughput) and at each offered rate
    // (the latency callers see while the server is asked for that many per
    // second). CPU per call says where the time goes (server or this client)
    // and is steadier than latency on a shared VM.
    const pid_t server_pid = (*stack)->pid(Service::kPersonalization);
    summaries.clear();
    for (int repetition = 1; repetition <= repetitions; ++repetition) {
      if (repetitions > 1) {
        std::printf("\nRepetition %d of %d\n", repetition, repetitions);
      }
      std::printf(
          "| concurrency | arrivals | calls | failures | "
          "throughput /s | waited for a slot | p50 ms | p90 ms | p99 ms | "
          "p99.9 "
          "ms | server CPU us/call | client CPU us/call |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
      size_t row = 0;
      for (const std::string& level : absl::GetFlag(FLAGS_concurrency)) {
        const int concurrency = std::stoi(level);
        for (const double rate : rates) {
          const std::string arrivals =
              rate > 0 ? absl::StrFormat("Poisson %.0f/s", rate)
                       : "closed loop";
          const double server_cpu = ProcessCpuSeconds(server_pid);
          const double client_cpu = SelfCpuSeconds();
          LevelResult result = RunLevel<v1::PredictResponse>(
              concurrency, absl::GetFlag(FLAGS_seconds_per_level),
              absl::GetFlag(FLAGS_max_requests_per_level), rate, issue_predict);
          const double calls =
              std::max<double>(1, result.latencies_ms.size() + result.failures);
          const double server_after = ProcessCpuSeconds(server_pid);
          // "n/a" rather than a made-up number when /proc could not be read.
          const std::string server_us =
              server_cpu < 0 || server_after < 0
                  ? "n/a"
                  : absl::StrFormat("%.0f",
                                    (server_after - server_cpu) / calls * 1e6);
          const double throughput = result.latencies_ms.size() / result.seconds;
          const double p99 = Percentile(result.latencies_ms, 0.99);
          std::printf(
              "| %d | %s | %zu | %d | %.0f | %.1f %% | %.3f | %.3f | "
              "%.3f "
              "| %.3f | %s | %.0f |\n",
              concurrency, arrivals.c_str(), result.latencies_ms.size(),
              result.failures, throughput,
              100.0 * result.waited_for_slot / calls,
              Percentile(result.latencies_ms, 0.5),
              Percentile(result.latencies_ms, 0.9), p99,
              Percentile(result.latencies_ms, 0.999), server_us.c_str(),
              (SelfCpuSeconds() - client_cpu) / calls * 1e6);
          std::fflush(stdout);
          if (const std::string prefix = absl::GetFlag(FLAGS_latencies_out);
              !prefix.empty()) {
            // In completion order, so that stalls show up as runs in time.
            std::ofstream out(absl::StrCat(
                prefix, concurrency, "-",
                rate > 0 ? absl::StrFormat("r%.0f", rate) : "closed",
                repetitions > 1 ? absl::StrCat("-", repetition) : "", ".txt"));
            for (double ms : result.latencies_ms) out << ms << "\n";
          }
          if (row == summaries.size()) {
            RowSummary summary;
            summary.label = absl::StrFormat("| %d | %s", concurrency, arrivals);
            summaries.push_back(std::move(summary));
          }
          if (concurrency == 8 && rate == 0 && repetition == 1) {
            comparison.push_back({security_mode, throughput, p99});
          }
          RowSummary& summary = summaries[row++];
          summary.p99_ms.push_back(p99);
          summary.throughputs.push_back(throughput);
          summary.failures += result.failures;
          summary.all_latencies_ms.insert(summary.all_latencies_ms.end(),
                                          result.latencies_ms.begin(),
                                          result.latencies_ms.end());
        }
      }
    }
    if (repetitions > 1) PrintRepetitionSummary(summaries);
  }
  if (comparison.size() > 1) {
    std::printf(
        "\nSecurity's cost (concurrency 8, closed loop, same binaries)\n"
        "| personalization port | throughput /s | p99 ms | throughput vs %s "
        "|\n|---|---|---|---|\n",
        comparison.back().mode.c_str());
    for (const ModeResult& mode : comparison) {
      std::printf("| %s | %.0f | %.3f | %.2f |\n", mode.mode.c_str(),
                  mode.throughput, mode.p99_ms,
                  mode.throughput / comparison.back().throughput);
    }
  }
  // The decision journal's cost, as deployed (TLS and tokens): rounds of
  // on and off a few seconds apart, so that a noisy neighbour hits both
  // alike. Odd rounds run on first, even ones off first, so that whatever
  // favours one place in a round (the first after the other's restart, or
  // the second) is not charged to one side.
  if (const int rounds = absl::GetFlag(FLAGS_journal_rounds); rounds > 0) {
    (*stack)->set_secure(Service::kPersonalization, true);
    send_tokens = true;
    std::vector<double> on, off;
    double decisions_per_second = 0;
    int64_t decisions_before = 0;
    const std::string db =
        TaacoStack::DatabasePath(root, Service::kPersonalization);
    auto count_decisions = [&db]() -> int64_t {
      absl::StatusOr<std::unique_ptr<SqlDatabase>> database =
          OpenSqlDatabase(db, ModelStore::Schema());
      if (!database.ok()) return -1;
      absl::StatusOr<SqlStatement> count = (*database)->Prepare(
          "SELECT COALESCE(SUM(decisions), 0) FROM decision_groups");
      if (!count.ok() || !count->Step().value_or(false)) return -1;
      return count->ColumnInt(0);
    };
    std::printf(
        "\nDecision journal's cost (concurrency 8, closed loop, TLS and "
        "tokens, %d rounds)\n| round | journal | throughput /s | p99 ms | "
        "decisions written /s |\n|---|---|---|---|---|\n",
        rounds);
    for (int round = 1; round <= rounds; ++round) {
      const bool on_first = round % 2 == 1;
      for (const bool journal : {on_first, !on_first}) {
        (*stack)->set_extra_flags(
            Service::kPersonalization,
            {journal ? "--decision_journal=true" : "--decision_journal=false"});
        if (absl::Status s = (*stack)->Restart(Service::kPersonalization);
            !s.ok()) {
          std::fprintf(stderr, "%s\n", s.ToString().c_str());
          return 1;
        }
        if (absl::Status s = connect_predict_callers(); !s.ok()) {
          std::fprintf(stderr, "%s\n", s.ToString().c_str());
          return 1;
        }
        LevelResult warm = RunLevel<v1::PredictResponse>(
            kWarmUpConcurrency, 600, std::max<int>(users, requests.size()) * 2,
            0, issue_predict);
        if (warm.failures > 0) return 1;
        // The warm-up's decisions are written before the level (and both
        // sides wait alike).
        absl::SleepFor(absl::Seconds(2));
        if (journal) decisions_before = count_decisions();
        LevelResult result = RunLevel<v1::PredictResponse>(
            8, absl::GetFlag(FLAGS_seconds_per_level),
            absl::GetFlag(FLAGS_max_requests_per_level), 0, issue_predict);
        const double throughput = result.latencies_ms.size() / result.seconds;
        std::string written = "";
        if (journal) {
          // What the journal holds once its writer is done (no change for
          // longer than its linger and a write) is what it kept; the rest
          // were dropped.
          int64_t now_stored = count_decisions();
          for (int wait = 0; wait < 10; ++wait) {
            absl::SleepFor(absl::Seconds(2));
            const int64_t later = count_decisions();
            if (later == now_stored) break;
            now_stored = later;
          }
          const int64_t stored = now_stored - decisions_before;
          decisions_per_second = stored / result.seconds;
          written = absl::StrFormat(
              "%.0f (%lld of %zu answers)", decisions_per_second,
              static_cast<long long>(stored), result.latencies_ms.size());
        }
        (journal ? on : off).push_back(throughput);
        std::printf("| %d | %s | %.0f | %.3f | %s |\n", round,
                    journal ? "on" : "off", throughput,
                    Percentile(result.latencies_ms, 0.99), written.c_str());
        std::fflush(stdout);
        if (result.failures > 0) return 1;
      }
    }
    // Each round's on and off run a few seconds apart: their ratio is what
    // the journal costs, with the machine's drift over the rounds (other
    // tenants of a shared host) mostly cancelled.
    std::vector<double> ratios;
    for (size_t i = 0; i < on.size(); ++i) ratios.push_back(on[i] / off[i]);
    std::sort(ratios.begin(), ratios.end());
    std::sort(on.begin(), on.end());
    std::sort(off.begin(), off.end());
    const double on_median = on[on.size() / 2],
                 off_median = off[off.size() / 2];
    std::printf("journal on / off, median throughput: %.0f / %.0f = %.3f\n",
                on_median, off_median, on_median / off_median);
    std::printf(
        "journal on / off, median of the rounds' ratios: %.3f "
        "(from %.3f to %.3f)\n",
        ratios[ratios.size() / 2], ratios.front(), ratios.back());
    // Bytes per stored decision: the journal's pages (table and indexes)
    // over the decisions its rows hold.
    absl::StatusOr<std::unique_ptr<SqlDatabase>> database =
        OpenSqlDatabase(db, ModelStore::Schema());
    if (database.ok()) {
      absl::StatusOr<SqlStatement> size = (*database)->Prepare(
          "SELECT (SELECT sum(pgsize) FROM dbstat WHERE name IN"
          " ('decision_groups', 'decision_groups_by_user',"
          " 'decision_groups_by_time')),"
          " (SELECT sum(decisions) FROM decision_groups),"
          " (SELECT sum(length(records)) FROM decision_groups),"
          " (SELECT count(*) FROM decision_groups)");
      if (size.ok() && size->Step().value_or(false) && size->ColumnInt(1) > 0) {
        const double decisions = static_cast<double>(size->ColumnInt(1));
        std::printf(
            "stored decisions: %lld in %lld groups, %.0f bytes each on disk "
            "(table and indexes), %.0f of them the compressed decision\n",
            static_cast<long long>(size->ColumnInt(1)),
            static_cast<long long>(size->ColumnInt(3)),
            size->ColumnDouble(0) / decisions,
            size->ColumnDouble(2) / decisions);
      }
    }
    (*stack)->set_extra_flags(Service::kPersonalization, {});
    if (absl::Status s = (*stack)->Restart(Service::kPersonalization);
        !s.ok()) {
      std::fprintf(stderr, "%s\n", s.ToString().c_str());
      return 1;
    }
  }
  // The feedback phase as deployed: every port secure again (the other
  // services call personalization over TLS with their certificates).
  if (!(*stack)->secure(Service::kPersonalization)) {
    (*stack)->set_secure(Service::kPersonalization, true);
    if (absl::Status s = (*stack)->Restart(Service::kPersonalization);
        !s.ok()) {
      std::fprintf(stderr, "%s\n", s.ToString().c_str());
      return 1;
    }
  }
  auto personalization =
      v1::Personalization::NewStub(secure_channel(Service::kPersonalization));

  // Feedback phase.
  const int feedback_users = absl::GetFlag(FLAGS_feedback_users);
  const std::string preferences =
      *ReadFileToString(data_dir + "/personas/personaA/preferences.jsonl");
  const std::string concepts =
      *ReadFileToString(data_dir + "/personas/personaA/all_concepts.json");
  for (int u = 0; u < feedback_users; ++u) {
    v1::ImportPersonaRequest request;
    request.set_user_id(absl::StrCat("fb-user-", u));
    request.set_preferences_jsonl(preferences);
    request.set_all_concepts_json(concepts);
    request.set_max_tasks(1);
    grpc::ClientContext context;
    v1::ImportPersonaResponse response;
    if (!feedback->ImportPersona(&context, request, &response).ok()) return 1;
  }
  std::vector<v1::SubmitFeedbackRequest> submissions;
  for (const TaskFeedback& task : tasks) {
    v1::SubmitFeedbackRequest request;
    TaskFeedbackToProto(task, request.mutable_task(),
                        request.mutable_preferences());
    submissions.push_back(std::move(request));
  }
  auto issue_feedback = [&](int i, int /*slot*/, grpc::ClientContext* context,
                            grpc::CompletionQueue* queue) {
    v1::SubmitFeedbackRequest request = submissions[i % submissions.size()];
    request.set_user_id(absl::StrCat("fb-user-", i % feedback_users));
    request.set_client_request_id(absl::StrCat("load-", i));
    return feedback->PrepareAsyncSubmitFeedback(context, request, queue);
  };
  LevelResult ingest = RunLevel<v1::SubmitFeedbackResponse>(
      64, absl::GetFlag(FLAGS_feedback_seconds), 1000000, 0, issue_feedback);
  std::printf("\nSubmitFeedback at concurrency 64 (%d users)\n",
              feedback_users);
  std::printf(
      "  %zu acknowledged in %.2f s = %.0f /s, %d failures%s; p50 %.2f ms, p99 "
      "%.2f ms\n",
      ingest.latencies_ms.size(), ingest.seconds,
      ingest.latencies_ms.size() / ingest.seconds, ingest.failures,
      ingest.failures ? (" (" + ingest.first_error + ")").c_str() : "",
      Percentile(ingest.latencies_ms, 0.5),
      Percentile(ingest.latencies_ms, 0.99));
  // Debouncing: how many models each user got for all that feedback, once
  // retraining has caught up (or the settle time ran out).
  const absl::Time settle_start = absl::Now();
  const absl::Time settle_deadline =
      settle_start + absl::Seconds(absl::GetFlag(FLAGS_settle_seconds));
  std::vector<v1::ModelInfo> infos(feedback_users);
  int settled = 0;
  while (true) {
    settled = 0;
    for (int u = 0; u < feedback_users; ++u) {
      grpc::ClientContext context;
      v1::GetModelInfoRequest request;
      request.set_user_id(absl::StrCat("fb-user-", u));
      if (!personalization->GetModelInfo(&context, request, &infos[u]).ok())
        continue;
      // Caught up: the model saw all the user's feedback (submissions went
      // round-robin, so acknowledged / users each, plus the import's task)
      // and nothing is pending.
      if (!infos[u].training_in_progress() && infos[u].model_version() > 0 &&
          infos[u].feedback_count() >=
              1 + static_cast<int>(ingest.latencies_ms.size()) /
                      feedback_users) {
        ++settled;
      }
    }
    if (settled == feedback_users || absl::Now() > settle_deadline) break;
    absl::SleepFor(absl::Milliseconds(500));
  }
  int64_t versions = 0;
  for (const v1::ModelInfo& info : infos) versions += info.model_version();
  std::printf(
      "  retraining: %d of %d users caught up %.0f s after the burst; %zu "
      "submissions "
      "caused %lld trainings in all (%.1f per user, the import's included)\n",
      settled, feedback_users,
      absl::ToDoubleSeconds(absl::Now() - settle_start),
      ingest.latencies_ms.size(), static_cast<long long>(versions),
      static_cast<double>(versions) / feedback_users);
  std::filesystem::remove_all(root);
  return 0;
}

}  // namespace
}  // namespace taaco

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  // The service binaries sit beside this one unless told otherwise.
  if (std::getenv("TAACO_BIN_DIR") == nullptr) {
    const std::filesystem::path self =
        std::filesystem::read_symlink("/proc/self/exe");
    setenv("TAACO_BIN_DIR", self.parent_path().c_str(), 1);
  }
  return taaco::Run();
}
