// What TuneAllocatorForTraining buys: the same default-configuration
// training of personaA's first 40 tasks in child processes with glibc's
// allocator settings as they come and as the binaries set them,
// alternating, in one run. Prints each run, the medians and their ratio.
//
//   build/bin/allocator_benchmark [--rounds=3]
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/dataset_loader.h"
#include "common/core/model/model_trainer.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "common/util/allocator_tuning.h"
#include "common/util/data_dir.h"

ABSL_FLAG(int, rounds, 3, "Trainings per setting");
ABSL_FLAG(std::string, data_dir, "",
          "The TAACo dataset (default: $TAACO_DATA_DIR or "
          "../shared/taaco-data)");

namespace taaco {
namespace {

// Seconds of one training, in this process; negative on failure.
double TrainOnce() {
  TaacoDataset dataset(ResolveDataDir(absl::GetFlag(FLAGS_data_dir)));
  absl::StatusOr<Vocabulary> vocabulary =
      dataset.LoadPersonaVocabulary("personaA");
  absl::StatusOr<std::vector<TaskFeedback>> feedback =
      dataset.LoadPersonaFeedback("personaA");
  absl::StatusOr<ConceptScoreTable> scores = dataset.LoadScoreTable();
  if (!vocabulary.ok() || !feedback.ok() || !scores.ok()) return -1;
  const std::vector<TaskFeedback> train(feedback->begin(),
                                        feedback->begin() + 40);
  absl::StatusOr<std::vector<Datapoint>> points =
      ExpandForTraining(train, *vocabulary);
  const HashedNgramEmbedder embedder;
  absl::StatusOr<std::unique_ptr<ModelTrainer>> trainer =
      ModelTrainer::Create(ModelConfig::Default(), *vocabulary, embedder);
  if (!points.ok() || !trainer.ok()) return -1;
  const auto start = std::chrono::steady_clock::now();
  if (!(*trainer)->Train(*points, *scores).ok()) return -1;
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
      .count();
}

// One training in a fresh child process, tuned or not.
double TrainInChild(bool tuned) {
  int pipe_fds[2];
  if (pipe(pipe_fds) != 0) return -1;
  const pid_t pid = fork();
  if (pid == 0) {
    close(pipe_fds[0]);
    if (tuned) TuneAllocatorForTraining();
    const double seconds = TrainOnce();
    const ssize_t written = write(pipe_fds[1], &seconds, sizeof(seconds));
    _exit(written == sizeof(seconds) ? 0 : 1);
  }
  close(pipe_fds[1]);
  double seconds = -1;
  if (read(pipe_fds[0], &seconds, sizeof(seconds)) != sizeof(seconds)) {
    seconds = -1;
  }
  close(pipe_fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  return seconds;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

}  // namespace
}  // namespace taaco

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  std::vector<double> as_shipped, tuned;
  for (int round = 0; round < std::max(1, absl::GetFlag(FLAGS_rounds));
       ++round) {
    for (const bool tune : {false, true}) {
      const double seconds = taaco::TrainInChild(tune);
      if (seconds < 0) {
        std::fprintf(stderr, "training failed (is the dataset there?)\n");
        return 1;
      }
      (tune ? tuned : as_shipped).push_back(seconds);
      std::printf(
          "round %d, %-22s %.2f s\n", round + 1,
          tune ? "TuneAllocatorForTraining:" : "glibc defaults:", seconds);
    }
  }
  const double ratio = taaco::Median(as_shipped) / taaco::Median(tuned);
  std::printf(
      "median training: glibc defaults %.2f s, tuned %.2f s: %.2fx faster "
      "tuned\n",
      taaco::Median(as_shipped), taaco::Median(tuned), ratio);
  return 0;
}
