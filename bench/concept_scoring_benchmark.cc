// concept-scoring speed: cached Score batches (in-process and over loopback
// gRPC) and LLM misses against a fake LLM that answers after 200 ms.
#include <filesystem>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "benchmark/benchmark.h"
#include "common/core/domain/dataset_loader.h"
#include "common/server/service_host.h"
#include "common/testing/fake_llm_server.h"
#include "common/util/data_dir.h"
#include "grpcpp/grpcpp.h"
#include "services/concept_scoring/concept_scoring_service.h"

namespace taaco {
namespace {

std::string FreshDb(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    absl::StrCat("taaco_cs_bench_", getpid());
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = dir / (name + ".db");
  for (const char* suffix : {"", "-wal", "-shm"}) {
    std::filesystem::remove(path.string() + suffix);
  }
  return path.string();
}

// A warm service (the dataset's GPT-4 ratings imported) and 50 cached pairs:
// one task's worth of queries.
struct WarmService {
  std::unique_ptr<ConceptScoringService> service;
  std::unique_ptr<ServiceHost> host;
  std::unique_ptr<v1::ConceptScoring::Stub> stub;
  v1::ScoreRequest batch;
};

WarmService& Warm() {
  static WarmService* warm = [] {
    auto* w = new WarmService;
    w->service = std::make_unique<ConceptScoringService>(
        ConceptScoringOptions(), *ScoreCache::Open(FreshDb("warm")));
    const std::string data_dir = ResolveDataDir("");
    if (!w->service->ImportDirectory(data_dir + "/concept_scores").ok()) {
      std::fprintf(stderr, "cannot import %s\n", data_dir.c_str());
      std::exit(1);
    }
    const std::vector<CachedRating> all =
        *w->service->cache().Snapshot({"gpt-4 (dataset)"}, 1 << 20);
    for (size_t i = 0; i < all.size() && w->batch.queries_size() < 50;
         i += 97) {
      v1::ScoreQuery* query = w->batch.add_queries();
      query->set_component_type(
          static_cast<v1::ComponentType>(static_cast<int>(all[i].type) + 1));
      query->set_component(all[i].component);
      query->set_concept_text(all[i].concept_text);
    }
    w->host = std::make_unique<ServiceHost>("bench");
    w->host->AddService(w->service.get(), "taaco.v1.ConceptScoring");
    if (!w->host->Start("127.0.0.1:0", "").ok()) std::exit(1);
    w->stub = v1::ConceptScoring::NewStub(
        grpc::CreateChannel(absl::StrCat("127.0.0.1:", w->host->port()),
                            grpc::InsecureChannelCredentials()));
    return w;
  }();
  return *warm;
}

// The handler alone: what the service spends per cached 50-pair batch.
void BM_ScoreCached50_ServerSide(benchmark::State& state) {
  WarmService& warm = Warm();
  grpc::ServerContext context;
  for (auto _ : state) {
    v1::ScoreResponse response;
    warm.service->Score(&context, &warm.batch, &response);
    if (response.results(0).source() != v1::SCORE_SOURCE_CACHE) {
      state.SkipWithError("not a cache hit");
    }
    benchmark::DoNotOptimize(response);
  }
  state.counters["pairs_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 50,
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ScoreCached50_ServerSide)->Unit(benchmark::kMicrosecond);

// One synchronous client over loopback gRPC.
void BM_ScoreCached50_Loopback(benchmark::State& state) {
  WarmService& warm = Warm();
  for (auto _ : state) {
    grpc::ClientContext context;
    v1::ScoreResponse response;
    const grpc::Status status =
        warm.stub->Score(&context, warm.batch, &response);
    if (!status.ok()) state.SkipWithError(status.error_message().c_str());
  }
  state.counters["pairs_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 50,
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ScoreCached50_Loopback)
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

// 1,000 distinct misses, sent as 20 concurrent Score calls of 50, against an
// LLM that takes 200 ms per answer. Serially that is 200 s.
void BM_ThousandMisses200ms(benchmark::State& state) {
  const int concurrency = static_cast<int>(state.range(0));
  taaco::testing::FakeLlmServer llm(
      [](const std::string&, const nlohmann::json&) {
        taaco::testing::FakeReply reply = taaco::testing::FakeReply::Chat("6");
        reply.delay = absl::Milliseconds(200);
        return reply;
      });
  if (!llm.Start().ok()) state.SkipWithError("fake LLM did not start");
  int round = 0;
  for (auto _ : state) {
    state.PauseTiming();
    ConceptScoringOptions options;
    options.llm.base_url = llm.base_url();
    options.llm.model = "fake";
    options.llm_concurrency = concurrency;
    options.trusted_scorers = {};
    ConceptScoringService service(
        options, *ScoreCache::Open(FreshDb(absl::StrCat("miss", round))));
    std::vector<v1::ScoreRequest> requests(20);
    for (int i = 0; i < 1000; ++i) {
      v1::ScoreQuery* query = requests[i % 20].add_queries();
      query->set_component_type(v1::COMPONENT_TYPE_OBJECT);
      query->set_component(absl::StrCat("object ", round, "-", i));
      query->set_concept_text("is heavy");
    }
    state.ResumeTiming();
    std::vector<std::thread> callers;
    std::atomic<int> answered{0};
    for (const v1::ScoreRequest& request : requests) {
      callers.emplace_back([&] {
        grpc::ServerContext context;
        v1::ScoreResponse response;
        service.Score(&context, &request, &response);
        for (const v1::ScoreResult& result : response.results()) {
          if (result.source() == v1::SCORE_SOURCE_LLM) answered.fetch_add(1);
        }
      });
    }
    for (std::thread& caller : callers) caller.join();
    if (answered.load() != 1000)
      state.SkipWithError("not every miss was answered");
    ++round;
  }
  state.counters["llm_requests"] = static_cast<double>(llm.requests()) / round;
  // How many times faster than asking one pair after another.
  state.counters["speedup_vs_serial"] =
      benchmark::Counter(200.0 * round, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ThousandMisses200ms)
    ->Arg(64)
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace taaco

BENCHMARK_MAIN();
