// The model end to end on a synthetic user built here: the trainer learns,
// the served model loaded from its blob explains, both are deterministic,
// blobs round-trip losslessly, and batches pack and pad consistently.
#include <random>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/core/domain/datapoint_expansion.h"
#include "common/core/domain/score_estimator.h"
#include "common/core/model/float_network_prediction.h"
#include "common/core/model/model_blob.h"
#include "common/core/model/model_trainer.h"
#include "common/core/model/sample_batch.h"
#include "common/core/model/served_model.h"
#include "common/core/text/hashed_ngram_embedder.h"
#include "gtest/gtest.h"
#include "tests/core/model/model_trainer_test_peer.h"
#include "tests/core/synthetic_user.h"

namespace taaco {
namespace {

using ::taaco::testing::OverfitConfig;

class TrainedModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    user_ = testing::MakeSyntheticUser();
    auto points = ExpandForTraining(user_.feedback, user_.vocabulary);
    ASSERT_TRUE(points.ok()) << points.status();
    points_ = *points;
  }

  std::unique_ptr<ModelTrainer> Trained(const ModelConfig& config,
                                        TrainingReport* report = nullptr) {
    auto trainer = ModelTrainer::Create(config, user_.vocabulary, embedder_);
    EXPECT_TRUE(trainer.ok()) << trainer.status();
    auto trained = (*trainer)->Train(points_, user_.scores);
    EXPECT_TRUE(trained.ok()) << trained.status();
    if (report != nullptr) *report = *trained;
    return *std::move(trainer);
  }

  // The served model loaded from the trainer's blob.
  std::unique_ptr<const ServedModel> Served(
      const ModelTrainer& trainer,
      const kernels::Kernels& kernels = kernels::ActiveKernels()) {
    auto served = ServedModel::Load(trainer.Serialize(), &embedder_, kernels);
    EXPECT_TRUE(served.ok()) << served.status();
    return *std::move(served);
  }

  // The served model's packed predictions against the trainer's float
  // network, on every point.
  void ExpectPackedMatchesFloat(const ServedModel& served,
                                const ModelTrainer& trainer);

  // Noise added to every bias. Trained on this little data, biases stay
  // near their zero start, and a packing that lost or misplaced one would
  // go unseen.
  std::unique_ptr<ModelTrainer> WithLargeBiases(
      std::unique_ptr<ModelTrainer> trainer) {
    std::mt19937 random(7);
    std::normal_distribution<float> noise(0.f, 0.3f);
    for (nn::Param<float>* param :
         ModelTrainerTestPeer::Network(*trainer).Params()) {
      if (!absl::EndsWith(param->name, ".bias")) continue;
      for (int i = 0; i < param->value.size(); ++i) {
        param->value.data()[i] += noise(random);
      }
    }
    return trainer;
  }

  testing::SyntheticUser user_;
  std::vector<Datapoint> points_;
  HashedNgramEmbedder embedder_;
};

TEST_F(TrainedModelTest, OverfitsAndExplainsWithTheRightToken) {
  TrainingReport report;
  auto model = Served(*Trained(OverfitConfig(), &report));
  EXPECT_EQ(report.datapoints, 20);
  EXPECT_EQ(report.unmatched_explanations, 0);
  EXPECT_DOUBLE_EQ(report.train_accuracy, 1.0);
  for (const Datapoint& point : points_) {
    auto prediction = model->Predict(point.task, point.state, user_.scores, 3);
    ASSERT_TRUE(prediction.ok()) << prediction.status();
    EXPECT_EQ(prediction->adaptation, point.label) << point.task.action;
    ASSERT_FALSE(prediction->explanations.empty());
    const ExplanationItem& top = prediction->explanations[0];
    if (point.trigger_state >= 0) {
      EXPECT_TRUE(top.is_state) << point.task.action << ": " << top.sentence;
      EXPECT_EQ(top.state_variable, "user is asleep");
      EXPECT_EQ(top.sentence, "user is asleep");
    } else if (!point.explanations.empty()) {
      EXPECT_FALSE(top.is_state) << point.task.action << ": " << top.sentence;
      EXPECT_EQ(top.pair, point.explanations[0]) << top.sentence;
      EXPECT_EQ(top.sentence, point.explanations[0].item +
                                  " is an object that is a fragile object");
    }
    double sum = 0;
    for (double p : prediction->probabilities) sum += p;
    EXPECT_NEAR(sum, 1.0, 1e-6);
    EXPECT_GT(top.probability, 0.0);
    EXPECT_LT(top.probability, 1.0);
  }
}

TEST_F(TrainedModelTest, ExplanationsNeverNameAFactThatDoesNotHold) {
  auto model = Served(*Trained(OverfitConfig()));
  const size_t num_states = user_.vocabulary.state_variables.size();
  for (const Datapoint& point : points_) {
    // Every token ranked: only the true facts may appear among them.
    std::vector<StateValue> all_false(num_states, StateValue::kFalse);
    auto none = model->Predict(point.task, all_false, user_.scores, 1000);
    ASSERT_TRUE(none.ok()) << none.status();
    ASSERT_FALSE(none->explanations.empty());
    for (const ExplanationItem& item : none->explanations) {
      EXPECT_FALSE(item.is_state) << item.sentence;
    }
    std::vector<StateValue> one_true = all_false;
    one_true[0] = StateValue::kTrue;
    auto one = model->Predict(point.task, one_true, user_.scores, 1000);
    ASSERT_TRUE(one.ok()) << one.status();
    int state_items = 0;
    for (const ExplanationItem& item : one->explanations) {
      if (!item.is_state) continue;
      ++state_items;
      EXPECT_EQ(item.state_variable, user_.vocabulary.state_variables[0]);
    }
    EXPECT_EQ(state_items, 1);
    EXPECT_EQ(one->explanations.size(), none->explanations.size() + 1);
  }
}

TEST_F(TrainedModelTest, TrueOnlyValuesMakeFalseAndUnknownTheSame) {
  const size_t num_states = user_.vocabulary.state_variables.size();
  const std::vector<StateValue> all_false(num_states, StateValue::kFalse);
  const std::vector<StateValue> all_unknown(num_states, StateValue::kUnknown);
  ModelConfig config = OverfitConfig();
  config.max_epochs = 20;
  for (bool true_only : {true, false}) {
    config.state_true_only = true_only;
    auto model = Served(*Trained(config));
    int differing = 0;
    for (const Datapoint& point : points_) {
      auto a = model->Predict(point.task, all_false, user_.scores, 1);
      auto b = model->Predict(point.task, all_unknown, user_.scores, 1);
      ASSERT_TRUE(a.ok() && b.ok());
      differing += a->probabilities != b->probabilities;
    }
    if (true_only) {
      EXPECT_EQ(differing, 0);
    } else {
      EXPECT_GT(differing, 0);  // signed values tell them apart
    }
  }
}

TEST_F(TrainedModelTest, SameSeedSameWeightsAndPredictions) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 20;
  config.dropout = 0.3;             // dropout and augmentation draw from the
  config.state_augmentation = 0.5;  // seeded rng too
  auto a = Trained(config);
  auto b = Trained(config);
  EXPECT_EQ(a->Serialize(), b->Serialize());
  config.seed += 1;
  auto c = Trained(config);
  EXPECT_NE(a->Serialize(), c->Serialize());
}

// Predict runs a packed, half-float copy of the encoder; the trainer's float
// network, with the concept projection per call, is the reference.
// One layer: it is the last (<OUT> only), with no precomputed projections;
// two: a first layer from the precomputed tables, then the last; three: a
// plain middle layer between them too.
TEST_F(TrainedModelTest, PackedPredictionsMatchTheFloatNetwork) {
  for (bool use_concepts : {true, false}) {
    for (int layers : {1, 2, 3}) {
      SCOPED_TRACE(
          absl::StrCat(use_concepts ? "concepts" : "no concepts (own texts)",
                       ", ", layers, " layers"));
      ModelConfig config = OverfitConfig();
      config.max_epochs = 30;
      config.use_concepts = use_concepts;
      config.layers = layers;
      auto trainer = WithLargeBiases(Trained(config));
      ExpectPackedMatchesFloat(*Served(*trainer), *trainer);
    }
  }
}

void TrainedModelTest::ExpectPackedMatchesFloat(const ServedModel& served,
                                                const ModelTrainer& trainer) {
  int same_adaptation = 0;
  for (const Datapoint& point : points_) {
    const Prediction packed =
        *served.Predict(point.task, point.state, user_.scores);
    const Prediction reference =
        *PredictWithFloatNetwork(trainer.snapshot(), trainer.featurizer(),
                                 point.task, point.state, user_.scores, 3);
    for (int c = 0; c < kNumAdaptations; ++c) {
      EXPECT_NEAR(packed.probabilities[c], reference.probabilities[c], 5e-3);
    }
    same_adaptation += packed.adaptation == reference.adaptation;
    ASSERT_EQ(packed.explanations.size(), reference.explanations.size());
    for (size_t k = 0; k < reference.explanations.size(); ++k) {
      EXPECT_NEAR(packed.explanations[k].probability,
                  reference.explanations[k].probability, 5e-3);
    }
  }
  EXPECT_GE(same_adaptation, static_cast<int>(points_.size()) - 1);
}

// The same blob loaded at every kernel level this CPU supports predicts what
// the float network predicts, up to each level's weight rounding (floats
// at the portable level, half floats or tiles at the others).
TEST_F(TrainedModelTest, EveryKernelLevelPredictsWhatTheFloatNetworkDoes) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 40;
  auto trainer = WithLargeBiases(Trained(config));
  for (kernels::KernelLevel level : kernels::SupportedKernelLevels()) {
    SCOPED_TRACE(kernels::KernelLevelName(level));
    ExpectPackedMatchesFloat(*Served(*trainer, **kernels::KernelsFor(level)),
                             *trainer);
  }
}

// A served model built from the trainer in memory (what the evaluation and
// a fresh training install) and one loaded from the blob (what a restart
// loads) answer bit-identically.
TEST_F(TrainedModelTest, ServedFromMemoryAndFromTheBlobPredictTheSame) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 30;
  auto trainer = Trained(config);
  auto in_memory = ServedModel::FromSnapshot(trainer->snapshot(), &embedder_);
  ASSERT_TRUE(in_memory.ok()) << in_memory.status();
  auto loaded = Served(*trainer);
  for (const Datapoint& point : points_) {
    const Prediction full =
        *(*in_memory)->Predict(point.task, point.state, user_.scores, 2);
    const Prediction slim =
        *loaded->Predict(point.task, point.state, user_.scores, 2);
    EXPECT_EQ(full.probabilities, slim.probabilities);
    ASSERT_EQ(full.explanations.size(), slim.explanations.size());
    for (size_t k = 0; k < full.explanations.size(); ++k) {
      EXPECT_EQ(full.explanations[k].sentence, slim.explanations[k].sentence);
    }
  }
}

TEST_F(TrainedModelTest, SerializationRoundTripIsBitIdentical) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 30;
  auto trainer = Trained(config);
  const std::string blob = trainer->Serialize();
  auto reloaded = ModelTrainer::FromBlob(blob, &embedder_);
  ASSERT_TRUE(reloaded.ok()) << reloaded.status();
  EXPECT_EQ((*reloaded)->Serialize(), blob);
  EXPECT_EQ((*reloaded)->config().StoredModelString(),
            config.StoredModelString());
  auto model = ServedModel::FromSnapshot(trainer->snapshot(), &embedder_);
  auto loaded = ServedModel::Load(blob, &embedder_);
  ASSERT_TRUE(model.ok() && loaded.ok());
  EXPECT_EQ((*loaded)->config().StoredModelString(),
            config.StoredModelString());
  for (const Datapoint& point : points_) {
    auto before = (*model)->Predict(point.task, point.state, user_.scores, 2);
    auto after = (*loaded)->Predict(point.task, point.state, user_.scores, 2);
    ASSERT_TRUE(before.ok() && after.ok());
    EXPECT_EQ(before->adaptation, after->adaptation);
    for (int c = 0; c < kNumAdaptations; ++c) {
      EXPECT_EQ(before->probabilities[c], after->probabilities[c]);
    }
    ASSERT_EQ(before->explanations.size(), after->explanations.size());
    for (size_t i = 0; i < before->explanations.size(); ++i) {
      EXPECT_EQ(before->explanations[i].probability,
                after->explanations[i].probability);
      EXPECT_EQ(before->explanations[i].sentence,
                after->explanations[i].sentence);
    }
  }
}

// A blob names only what a reader answers with, so that a replica of an
// earlier release, which refuses fields it does not know, still reads the
// models a newer one trains with training fields of its own
// (prior_anchor, for one).
TEST_F(TrainedModelTest, ABlobCarriesOnlyTheFieldsThatShapeTheModel) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 1;
  config.prior_anchor = 7;
  config.seed = 99;
  const std::string blob = Trained(config)->Serialize();
  absl::StatusOr<ModelBlobReader> reader = ModelBlobReader::Open(blob);
  ASSERT_TRUE(reader.ok()) << reader.status();
  absl::StatusOr<std::string> stored = reader->GetString();
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(*stored, absl::StrCat("part_width=", config.part_width, " heads=",
                                  config.heads, " layers=", config.layers,
                                  " ff_width=", config.ff_width,
                                  " use_concepts=1 state_true_only=1"));
  absl::StatusOr<std::unique_ptr<const ServedModel>> loaded =
      ServedModel::Load(blob, &embedder_);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ((*loaded)->config().prior_anchor, ModelConfig().prior_anchor);
}

TEST_F(TrainedModelTest, CorruptOrTruncatedBlobsFailCleanly) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 1;
  const std::string blob = Trained(config)->Serialize();
  std::string flipped = blob;
  flipped[blob.size() / 2] ^= 0x40;
  EXPECT_EQ(ServedModel::Load(flipped, &embedder_).status().code(),
            absl::StatusCode::kDataLoss);
  EXPECT_EQ(ModelTrainer::FromBlob(flipped, &embedder_).status().code(),
            absl::StatusCode::kDataLoss);
  for (size_t length :
       {size_t{0}, size_t{5}, size_t{27}, blob.size() / 3, blob.size() - 1}) {
    auto loaded = ServedModel::Load(blob.substr(0, length), &embedder_);
    EXPECT_FALSE(loaded.ok()) << "length " << length;
  }
  EXPECT_FALSE(ServedModel::Load(std::string(4096, 'x'), &embedder_).ok());
  EXPECT_FALSE(ServedModel::Load(blob + "extra", &embedder_).ok());
  HashedNgramEmbedder other(128);
  EXPECT_EQ(ServedModel::Load(blob, &other).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(ModelTrainer::FromBlob(blob, &other).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST_F(TrainedModelTest, PaddedBatchEqualsPackedBatchEqualsPerSample) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 5;
  auto model = Trained(config);
  nn::TaacoNetwork<float>& network = ModelTrainerTestPeer::Network(*model);
  auto batch_of = [&](const std::vector<const ModelSample*>& samples,
                      int pad_to, nn::Matrix<float>& storage) {
    return MakeSampleBatch(samples, pad_to, true, embedder_.dimension(),
                           model->snapshot().concept_texts, storage);
  };
  // Samples of different lengths: one object vs two objects.
  Task two_objects = user_.feedback[0].task;
  two_objects.objects.push_back("towel");
  std::vector<ModelSample> samples;
  for (const Task* task :
       {&user_.feedback[0].task, &two_objects, &user_.feedback[3].task}) {
    auto sample = model->featurizer().Featurize(
        *task, {StateValue::kTrue, StateValue::kUnknown, StateValue::kFalse},
        user_.scores);
    ASSERT_TRUE(sample.ok()) << sample.status();
    samples.push_back(*std::move(sample));
  }
  ASSERT_NE(samples[0].tokens.size(), samples[1].tokens.size());
  std::vector<const ModelSample*> pointers;
  for (const auto& s : samples) pointers.push_back(&s);
  nn::Matrix<float> storage;
  const auto packed = batch_of(pointers, 0, storage);
  const auto padded = batch_of(pointers, 40, storage);
  EXPECT_GT(padded.layout.num_rows, packed.layout.num_rows);
  nn::TaacoNetwork<float>::Output packed_out, padded_out;
  network.Forward(packed, 0.0, nullptr, packed_out);
  network.Forward(padded, 0.0, nullptr, padded_out);
  for (size_t s = 0; s < samples.size(); ++s) {
    nn::TaacoNetwork<float>::Output single;
    network.Forward(batch_of({pointers[s]}, 0, storage), 0.0, nullptr, single);
    for (int c = 0; c < 4; ++c) {
      EXPECT_NEAR(packed_out.logits(s, c), padded_out.logits(s, c), 1e-5);
      EXPECT_NEAR(packed_out.logits(s, c), single.logits(0, c), 1e-5);
    }
    ASSERT_EQ(padded_out.out_attention[s].size(),
              static_cast<Eigen::Index>(samples[s].tokens.size()));
    for (Eigen::Index i = 0; i < packed_out.out_attention[s].size(); ++i) {
      EXPECT_NEAR(packed_out.out_attention[s](i),
                  padded_out.out_attention[s](i), 1e-6);
      EXPECT_NEAR(packed_out.out_attention[s](i), single.out_attention[0](i),
                  1e-6);
    }
  }
}

TEST_F(TrainedModelTest, PaddedGradientsEqualPackedGradients) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 2;
  auto model = Trained(config);
  nn::TaacoNetwork<float>& network = ModelTrainerTestPeer::Network(*model);
  std::vector<ModelSample> samples;
  for (int i : {0, 1, 2}) {
    auto sample = model->featurizer().Featurize(points_[i].task,
                                                points_[i].state, user_.scores);
    ASSERT_TRUE(sample.ok());
    samples.push_back(*std::move(sample));
  }
  std::vector<const ModelSample*> pointers;
  for (const auto& s : samples) pointers.push_back(&s);
  auto gradients = [&](int pad_to) {
    nn::Matrix<float> storage;
    auto batch = MakeSampleBatch(pointers, pad_to, true, embedder_.dimension(),
                                 model->snapshot().concept_texts, storage);
    batch.labels = {0, 2, 1};
    batch.explanation_positions = {{1}, {}, {2, 3}};
    batch.has_explanation = {1, 0, 1};
    for (auto* p : network.Params()) p->ZeroGrad();
    network.ForwardBackward(batch, 20.0, 0.0, nullptr);
    std::vector<nn::Matrix<float>> grads;
    for (auto* p : network.Params()) grads.push_back(p->grad);
    return grads;
  };
  const auto packed = gradients(0);
  const auto padded = gradients(50);
  ASSERT_EQ(packed.size(), padded.size());
  for (size_t i = 0; i < packed.size(); ++i) {
    const float scale = std::max(1.0f, packed[i].cwiseAbs().maxCoeff());
    EXPECT_LT((packed[i] - padded[i]).cwiseAbs().maxCoeff(), 1e-4f * scale)
        << network.Params()[i]->name;
  }
}

TEST_F(TrainedModelTest, MissingScoreAndWrongStateWidthAreErrors) {
  auto trainer =
      ModelTrainer::Create(OverfitConfig(), user_.vocabulary, embedder_);
  ASSERT_TRUE(trainer.ok());
  auto model = ServedModel::FromSnapshot((*trainer)->snapshot(), &embedder_);
  ASSERT_TRUE(model.ok());
  Task unknown = user_.feedback[0].task;
  unknown.objects = {"never scored object"};
  auto missing = (*model)->Predict(
      unknown, std::vector<StateValue>(3, StateValue::kUnknown), user_.scores);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("never scored object"),
            std::string::npos);
  auto wrong = (*model)->Predict(user_.feedback[0].task,
                                 std::vector<StateValue>(2), user_.scores);
  EXPECT_EQ(wrong.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(TrainedModelTest, AnAnswerOnEstimatedScoresIsNoSurerThanThey) {
  auto model = Served(*Trained(OverfitConfig()));
  for (const Datapoint& point : points_) {
    if (point.trigger_state >= 0) continue;  // decided by a fact, not a score
    const std::vector<ConceptPair> pairs = model->RequiredScores(point.task);
    std::vector<double> scores;
    for (const ConceptPair& pair : pairs) {
      scores.push_back(
          *user_.scores.Find(pair.type, pair.item, pair.concept_text));
    }
    auto rated = model->Predict(point.task, point.state, scores, 1);
    auto rated_again = model->Predict(point.task, point.state, scores, 1,
                                      std::vector<double>(pairs.size(), 0.0));
    auto guessed = model->Predict(point.task, point.state, scores, 1,
                                  std::vector<double>(pairs.size(), 1.0));
    ASSERT_TRUE(rated.ok() && rated_again.ok() && guessed.ok());
    EXPECT_EQ(rated->estimated_share, 0);
    EXPECT_EQ(rated_again->probabilities, rated->probabilities);
    // Everything it attends to among the task's tokens, but the state
    // facts, is a guess.
    EXPECT_GT(guessed->estimated_share, 0.3) << point.task.action;
    EXPECT_LE(guessed->estimated_share, 1.0);
    EXPECT_EQ(guessed->adaptation, rated->adaptation);
    const int best = static_cast<int>(rated->adaptation);
    EXPECT_LT(guessed->probabilities[best], rated->probabilities[best]);
    double sum = 0;
    for (int c = 0; c < kNumAdaptations; ++c) {
      sum += guessed->probabilities[c];
      EXPECT_NEAR(guessed->probabilities[c],
                  (1 - guessed->estimated_share) * rated->probabilities[c] +
                      guessed->estimated_share / kNumAdaptations,
                  1e-12);
    }
    EXPECT_NEAR(sum, 1.0, 1e-9);
  }
  auto wrong_width = model->Predict(
      points_[0].task, points_[0].state,
      std::vector<double>(model->RequiredScores(points_[0].task).size(), 0.5),
      1, std::vector<double>(1, 1.0));
  EXPECT_EQ(wrong_width.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(TrainedModelTest, AParaphraseOfARatedTaskGetsItsAnswer) {
  auto model = Served(*Trained(OverfitConfig()));
  // What concept-scoring would hold: the user's rated pairs.
  std::vector<RatedComponentScore> ratings;
  for (const TaskFeedback& task : user_.feedback) {
    for (const ConceptPair& pair : model->RequiredScores(task.task)) {
      ratings.push_back(
          {pair.type, pair.item, pair.concept_text,
           *user_.scores.Find(pair.type, pair.item, pair.concept_text)});
    }
  }
  ScoreEstimator estimator;
  estimator.Build(ratings);
  const std::vector<StateValue> awake(user_.vocabulary.state_variables.size(),
                                      StateValue::kFalse);
  int compared = 0;
  for (const TaskFeedback& rated : user_.feedback) {
    const std::string& object = rated.task.objects[0];
    const std::string objects =
        absl::StrCat(object, absl::EndsWith(object, "s") ? "es" : "s");
    Task paraphrase = rated.task;
    paraphrase.action = absl::StrCat("carrying the ", objects, " away");
    paraphrase.objects = {objects};
    std::vector<double> scores, uncertainty;
    for (const ConceptPair& pair : model->RequiredScores(paraphrase)) {
      if (auto score =
              user_.scores.Find(pair.type, pair.item, pair.concept_text)) {
        scores.push_back(*score);
        uncertainty.push_back(0);
        continue;
      }
      const ScoreEstimate estimate =
          estimator.Estimate(pair.type, pair.item, pair.concept_text);
      scores.push_back(estimate.score);
      uncertainty.push_back(estimate.uncertainty);
    }
    auto original = model->Predict(rated.task, awake, user_.scores, 1);
    auto reworded = model->Predict(paraphrase, awake, scores, 1, uncertainty);
    ASSERT_TRUE(original.ok() && reworded.ok());
    EXPECT_EQ(reworded->adaptation, original->adaptation)
        << paraphrase.objects[0];
    EXPECT_GT(reworded->estimated_share, 0) << paraphrase.objects[0];
    ++compared;
  }
  EXPECT_EQ(compared, 10);
}

TEST(EstimatedShareTest, WeighsEachConceptTokensAttentionByItsUncertainty) {
  ModelSample sample;
  sample.tokens = {{nn::TokenKind::kOut, 0, 0, 0, 0},
                   {nn::TokenKind::kConcept, 0, 0, 0, 0.5f},
                   {nn::TokenKind::kConcept, 0, 1, 0, 0.5f},
                   {nn::TokenKind::kState, nn::kStateTypeSlot, 0, 0, 1.f}};
  // <OUT>'s attention to itself is left out: the task's tokens hold 0.5.
  const std::vector<float> attention = {0.5f, 0.25f, 0.125f, 0.125f};
  EXPECT_DOUBLE_EQ(EstimatedShare(sample, attention, {1.0, 0.0}), 0.5);
  EXPECT_DOUBLE_EQ(EstimatedShare(sample, attention, {0.5, 1.0}), 0.5);
  EXPECT_DOUBLE_EQ(EstimatedShare(sample, attention, {}), 0.0);
  Prediction prediction;
  prediction.probabilities = {1.0, 0.0, 0.0, 0.0};
  DiscountEstimatedScores(0.5, prediction);
  EXPECT_EQ(prediction.estimated_share, 0.5);
  EXPECT_DOUBLE_EQ(prediction.probabilities[0], 0.625);
  EXPECT_DOUBLE_EQ(prediction.probabilities[3], 0.125);
  // A floor of 0.7 now turns the sure-looking DO_NOW into REMIND.
  EXPECT_EQ(ConservativeAdaptation(prediction.probabilities, 0.7),
            Adaptation::kRemind);
}

TEST(ExplanationSentenceTest, ReadsNaturally) {
  EXPECT_EQ(
      ExplanationSentence({ComponentType::kObject, "electric drill",
                           "can easily hurt someone without intending to"}),
      "electric drill is an object that can easily hurt someone without "
      "intending to");
  EXPECT_EQ(
      ExplanationSentence({ComponentType::kAction, "watering plants",
                           "that a user might want to be carried out"}),
      "watering plants is an action that a user might want to be carried out");
  EXPECT_EQ(ExplanationSentence({ComponentType::kLocation, "garden",
                                 "is a location outside the house"}),
            "garden is a location that is a location outside the house");
}

}  // namespace
}  // namespace taaco
