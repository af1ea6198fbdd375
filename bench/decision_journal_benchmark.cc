// What the decision journal costs the thread that answers a Predict: the
// record's serialization alone, and DecisionJournal::Record (id, record,
// queue) into a journal on a real SQLite file, its writes left out of the
// time; and what it costs its writer thread, per decision written. The
// answer is one as Predict gives it (a kitchen task, eight state
// variables, three explanations with their sentences).
//
//   build/bin/decision_journal_benchmark

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/api/proto_conversion.h"
#include "common/core/domain/task_types.h"
#include "common/core/model/prediction.h"
#include "common/storage/sql_database.h"
#include "services/personalization/decision_group_codec.h"
#include "services/personalization/decision_journal.h"
#include "services/personalization/model_store.h"

namespace taaco {
namespace {

struct Decision {
  v1::Task task;
  v1::WorldState state;
  v1::PredictResponse answer;
};

Decision KitchenDecision() {
  Decision d;
  d.task.set_action("cleaning kitchen sink and running the garbage disposal");
  d.task.set_activity("cleaning the kitchen");
  for (const char* object :
       {"sponge", "dish soap", "electric switch", "kitchen sink", "faucet"}) {
    d.task.add_objects(object);
  }
  d.task.add_locations("kitchen");
  int i = 0;
  for (const char* name :
       {"adverse weather conditions", "early in the morning",
        "guests are present", "user is asleep", "user is in a rush",
        "user is injured or disabled", "user is nearby", "weekend"}) {
    v1::StateVariable* variable = d.state.add_variables();
    variable->set_name(name);
    variable->set_value(i++ % 3 == 0);
  }
  d.answer.set_adaptation(v1::ADAPTATION_DO_LATER);
  for (int a = 1; a <= 4; ++a) {
    v1::AdaptationProbability* p = d.answer.add_probabilities();
    p->set_adaptation(static_cast<v1::Adaptation>(a));
    p->set_probability(0.25);
  }
  const std::string action = d.task.action();
  for (const ConceptPair& reason :
       {ConceptPair{ComponentType::kActivity, "cleaning the kitchen",
                    "is a mundane chore"},
        ConceptPair{ComponentType::kAction, action, "makes a lot of noise"},
        ConceptPair{ComponentType::kAction, action,
                    "is one which a user might be particular about if they "
                    "are picky about their food"}}) {
    v1::Explanation* explanation = d.answer.add_explanations();
    v1::ConceptRef* ref = explanation->mutable_concept_ref();
    ref->set_component_type(ComponentTypeToProto(reason.type));
    ref->set_component(reason.item);
    ref->set_concept_text(reason.concept_text);
    explanation->set_probability(0.6);
    explanation->set_sentence(ExplanationSentence(reason));
  }
  d.answer.set_model_version(3);
  d.answer.set_model_source(v1::MODEL_SOURCE_USER);
  return d;
}

void BM_SerializeRecord(benchmark::State& state) {
  const Decision d = KitchenDecision();
  std::string record;
  const std::string id = "dec_01a2a9daa2a009acc1d3e5baa6eb";
  for (auto _ : state) {
    DecisionGroupCodec::SerializeRecord(id, 1766620800000, "robot-842", d.task,
                                        d.state, d.answer, record);
    benchmark::DoNotOptimize(record.data());
  }
  state.counters["bytes"] = static_cast<double>(record.size());
}
BENCHMARK(BM_SerializeRecord);

// Runs `body` on a journal with `options` over a SQLite file of its own,
// removed after.
void WithJournal(benchmark::State& state, DecisionJournal::Options options,
                 const std::function<void(DecisionJournal&)>& body) {
  const std::filesystem::path directory =
      std::filesystem::temp_directory_path() /
      absl::StrCat("taaco-journal-bench-", getpid());
  std::filesystem::create_directories(directory);
  {
    absl::StatusOr<std::unique_ptr<SqlDatabase>> database = OpenSqlDatabase(
        (directory / "journal.db").string(), ModelStore::Schema());
    if (database.ok()) {
      DecisionJournal journal(*std::move(database), options);
      body(journal);
    } else {
      state.SkipWithError(database.status().ToString().c_str());
    }
  }
  std::filesystem::remove_all(directory);
}

std::vector<std::string> Users() {
  std::vector<std::string> users;
  for (int u = 0; u < 1000; ++u) users.push_back(absl::StrCat("user-", u));
  return users;
}

// Record as Predict calls it, 1 000 users in turn, into a journal on a
// SQLite file; every 8 000 decisions the clock stops while the writer
// writes them, so that every Record queues (none finds the queue full).
void BM_RecordDecision(benchmark::State& state) {
  WithJournal(state, {}, [&state](DecisionJournal& journal) {
    const Decision d = KitchenDecision();
    v1::PredictResponse answer = d.answer;
    const std::vector<std::string> users = Users();
    size_t next = 0;
    int64_t recorded = 0;
    int64_t dropped = 0;
    for (auto _ : state) {
      if (!journal.Record(users[next], absl::ToUnixMillis(absl::Now()),
                          "robot-842", d.task, d.state, answer)) {
        ++dropped;
      }
      next = (next + 1) % users.size();
      if (++recorded % 8000 == 0) {
        state.PauseTiming();
        journal.Flush();
        state.ResumeTiming();
      }
    }
    journal.Flush();
    state.counters["dropped"] = static_cast<double>(dropped);
  });
}
BENCHMARK(BM_RecordDecision)->Iterations(200000);

// What the writer thread spends per decision, as at the load tool's rate:
// 6 000 decisions of 1 000 users (six each, a second's worth at 6 000
// Predicts a second) queued, then written as one batch (grouped per user,
// compressed, inserted, committed) into a journal on a SQLite file that
// already holds earlier batches. The time is the write's alone, per
// decision. A linger longer than any iteration: each batch is written by
// the Flush that the clock measures.
void BM_WriteDecisions(benchmark::State& state) {
  WithJournal(state, {.linger = absl::Hours(1)},
              [&state](DecisionJournal& journal) {
                const Decision d = KitchenDecision();
                v1::PredictResponse answer = d.answer;
                const std::vector<std::string> users = Users();
                constexpr int kBatch = 6000;
                int64_t dropped = 0;
                for (auto _ : state) {
                  state.PauseTiming();
                  for (int i = 0; i < kBatch; ++i) {
                    if (!journal.Record(users[i % users.size()],
                                        absl::ToUnixMillis(absl::Now()),
                                        "robot-842", d.task, d.state, answer)) {
                      ++dropped;
                    }
                  }
                  state.ResumeTiming();
                  journal.Flush();
                }
                state.counters["dropped"] = static_cast<double>(dropped);
                state.counters["per_decision"] = benchmark::Counter(
                    static_cast<double>(state.iterations()) * kBatch,
                    benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
              });
}
BENCHMARK(BM_WriteDecisions)
    ->Iterations(40)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace taaco

BENCHMARK_MAIN();
