// The model end to end on a synthetic user built here: it learns, explains,
// is deterministic, serializes losslessly, and packs/pads consistently.
#include "common/core/taaco_model.h"

#include <random>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/core/datapoint_expansion.h"
#include "common/core/hashed_ngram_embedder.h"
#include "gtest/gtest.h"
#include "tests/core/synthetic_user.h"

namespace taaco {
namespace {

ModelConfig OverfitConfig() {
  ModelConfig config;
  config.ff_width = 64;
  config.dropout = 0.0;
  config.state_augmentation = 0.0;
  config.max_epochs = 150;
  config.learning_rate = 3e-3;
  config.batch_size = 8;
  config.seed = 3;
  return config;
}

class TaacoModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    user_ = testing::MakeSyntheticUser();
    auto points = ExpandForTraining(user_.feedback, user_.vocabulary);
    ASSERT_TRUE(points.ok()) << points.status();
    points_ = *points;
  }

  std::unique_ptr<TaacoModel> Trained(const ModelConfig& config,
                                      TrainingReport* report = nullptr) {
    auto model = TaacoModel::Create(config, user_.vocabulary, embedder_);
    EXPECT_TRUE(model.ok()) << model.status();
    auto trained = (*model)->Train(points_, user_.scores);
    EXPECT_TRUE(trained.ok()) << trained.status();
    if (report != nullptr) *report = *trained;
    return *std::move(model);
  }

  // Predict's packed path against the float network, on every point.
  void ExpectPackedMatchesFloat(std::unique_ptr<TaacoModel> model);

  // The model with noise added to every bias, packed anew. Trained on this
  // little data, biases stay near their zero start, and a packing that lost
  // or misplaced one would go unseen.
  std::unique_ptr<TaacoModel> WithLargeBiases(
      std::unique_ptr<TaacoModel> model) {
    std::mt19937 random(7);
    std::normal_distribution<float> noise(0.f, 0.3f);
    for (nn::Param<float>* param : model->network().Params()) {
      if (!absl::EndsWith(param->name, ".bias")) continue;
      for (int i = 0; i < param->value.size(); ++i) {
        param->value.data()[i] += noise(random);
      }
    }
    auto blob = model->Serialize();
    EXPECT_TRUE(blob.ok()) << blob.status();
    auto repacked = TaacoModel::Deserialize(*blob, &embedder_);
    EXPECT_TRUE(repacked.ok()) << repacked.status();
    return *std::move(repacked);
  }

  testing::SyntheticUser user_;
  std::vector<Datapoint> points_;
  HashedNgramEmbedder embedder_;
};

TEST_F(TaacoModelTest, OverfitsAndExplainsWithTheRightToken) {
  TrainingReport report;
  auto model = Trained(OverfitConfig(), &report);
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

TEST_F(TaacoModelTest, ExplanationsNeverNameAFactThatDoesNotHold) {
  auto model = Trained(OverfitConfig());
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

TEST_F(TaacoModelTest, TrueOnlyValuesMakeFalseAndUnknownTheSame) {
  const size_t num_states = user_.vocabulary.state_variables.size();
  const std::vector<StateValue> all_false(num_states, StateValue::kFalse);
  const std::vector<StateValue> all_unknown(num_states, StateValue::kUnknown);
  ModelConfig config = OverfitConfig();
  config.max_epochs = 20;
  for (bool true_only : {true, false}) {
    config.state_true_only = true_only;
    auto model = Trained(config);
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

TEST_F(TaacoModelTest, SameSeedSameWeightsAndPredictions) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 20;
  config.dropout = 0.3;             // dropout and augmentation draw from the
  config.state_augmentation = 0.5;  // seeded rng too
  auto a = Trained(config);
  auto b = Trained(config);
  EXPECT_EQ(*a->Serialize(), *b->Serialize());
  config.seed += 1;
  auto c = Trained(config);
  EXPECT_NE(*a->Serialize(), *c->Serialize());
}

// Predict runs a packed, half-float copy of the encoder; network() makes it
// fall back to the float training network and per-call concept projection.
// One layer: it is the last (<OUT> only), with no precomputed projections;
// two: a first layer from the precomputed tables, then the last; three: a
// plain middle layer between them too.
TEST_F(TaacoModelTest, PackedPredictionsMatchTheFloatNetwork) {
  for (bool use_concepts : {true, false}) {
    for (int layers : {1, 2, 3}) {
      SCOPED_TRACE(
          absl::StrCat(use_concepts ? "concepts" : "no concepts (own texts)",
                       ", ", layers, " layers"));
      ModelConfig config = OverfitConfig();
      config.max_epochs = 30;
      config.use_concepts = use_concepts;
      config.layers = layers;
      ExpectPackedMatchesFloat(WithLargeBiases(Trained(config)));
    }
  }
}

void TaacoModelTest::ExpectPackedMatchesFloat(
    std::unique_ptr<TaacoModel> model) {
  std::vector<Prediction> packed;
  for (const Datapoint& point : points_) {
    packed.push_back(*model->Predict(point.task, point.state, user_.scores));
  }
  model->network();
  int same_adaptation = 0;
  for (size_t i = 0; i < points_.size(); ++i) {
    const Prediction reference =
        *model->Predict(points_[i].task, points_[i].state, user_.scores);
    for (int c = 0; c < kNumAdaptations; ++c) {
      EXPECT_NEAR(packed[i].probabilities[c], reference.probabilities[c], 5e-3);
    }
    same_adaptation += packed[i].adaptation == reference.adaptation;
    ASSERT_EQ(packed[i].explanations.size(), reference.explanations.size());
    for (size_t k = 0; k < reference.explanations.size(); ++k) {
      EXPECT_NEAR(packed[i].explanations[k].probability,
                  reference.explanations[k].probability, 5e-3);
    }
  }
  EXPECT_GE(same_adaptation, static_cast<int>(points_.size()) - 1);
}

// The same blob loaded at every kernel level this CPU supports predicts what
// the float network predicts, up to each level's weight rounding (floats
// at the portable level, half floats or tiles at the others).
TEST_F(TaacoModelTest, EveryKernelLevelPredictsWhatTheFloatNetworkDoes) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 40;
  const std::string blob = *WithLargeBiases(Trained(config))->Serialize();
  for (kernels::KernelLevel level : kernels::SupportedKernelLevels()) {
    SCOPED_TRACE(kernels::KernelLevelName(level));
    auto model = TaacoModel::Deserialize(blob, &embedder_,
                                         TaacoModel::ModelUse::kTrainAndPredict,
                                         **kernels::KernelsFor(level));
    ASSERT_TRUE(model.ok()) << model.status();
    ExpectPackedMatchesFloat(*std::move(model));
  }
}

TEST_F(TaacoModelTest, PredictOnlyModelsPredictTheSameAndRefuseToTrainOrSave) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 30;
  auto model = Trained(config);
  const std::string blob = *model->Serialize();
  auto loaded = TaacoModel::Deserialize(blob, &embedder_,
                                        TaacoModel::ModelUse::kPredictOnly);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  for (const Datapoint& point : points_) {
    const Prediction full =
        *model->Predict(point.task, point.state, user_.scores, 2);
    const Prediction slim =
        *(*loaded)->Predict(point.task, point.state, user_.scores, 2);
    EXPECT_EQ(full.probabilities, slim.probabilities);
    ASSERT_EQ(full.explanations.size(), slim.explanations.size());
    for (size_t k = 0; k < full.explanations.size(); ++k) {
      EXPECT_EQ(full.explanations[k].sentence, slim.explanations[k].sentence);
    }
  }
  EXPECT_EQ((*loaded)->Serialize().status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ((*loaded)->Train(points_, user_.scores).status().code(),
            absl::StatusCode::kFailedPrecondition);
  // A model that was trained here can be slimmed once it is saved.
  model->ReleaseTrainingState();
  EXPECT_EQ(model->Serialize().status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(model->Predict(points_[0].task, points_[0].state, user_.scores, 2)
                ->probabilities,
            (*loaded)
                ->Predict(points_[0].task, points_[0].state, user_.scores, 2)
                ->probabilities);
}

TEST_F(TaacoModelTest, SerializationRoundTripIsBitIdentical) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 30;
  auto model = Trained(config);
  const std::string blob = *model->Serialize();
  auto loaded = TaacoModel::Deserialize(blob, &embedder_);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(*(*loaded)->Serialize(), blob);
  EXPECT_EQ((*loaded)->config().ToString(), config.ToString());
  for (const Datapoint& point : points_) {
    auto before = model->Predict(point.task, point.state, user_.scores, 2);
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

TEST_F(TaacoModelTest, CorruptOrTruncatedBlobsFailCleanly) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 1;
  const std::string blob = *Trained(config)->Serialize();
  std::string flipped = blob;
  flipped[blob.size() / 2] ^= 0x40;
  EXPECT_EQ(TaacoModel::Deserialize(flipped, &embedder_).status().code(),
            absl::StatusCode::kDataLoss);
  for (size_t length :
       {size_t{0}, size_t{5}, size_t{27}, blob.size() / 3, blob.size() - 1}) {
    auto loaded = TaacoModel::Deserialize(blob.substr(0, length), &embedder_);
    EXPECT_FALSE(loaded.ok()) << "length " << length;
  }
  EXPECT_FALSE(
      TaacoModel::Deserialize(std::string(4096, 'x'), &embedder_).ok());
  EXPECT_FALSE(TaacoModel::Deserialize(blob + "extra", &embedder_).ok());
  HashedNgramEmbedder other(128);
  EXPECT_EQ(TaacoModel::Deserialize(blob, &other).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST_F(TaacoModelTest, PaddedBatchEqualsPackedBatchEqualsPerSample) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 5;
  auto model = Trained(config);
  // Samples of different lengths: one object vs two objects.
  Task two_objects = user_.feedback[0].task;
  two_objects.objects.push_back("towel");
  std::vector<TaacoModel::Sample> samples;
  for (const Task* task :
       {&user_.feedback[0].task, &two_objects, &user_.feedback[3].task}) {
    auto sample = model->Featurize(
        *task, {StateValue::kTrue, StateValue::kUnknown, StateValue::kFalse},
        user_.scores);
    ASSERT_TRUE(sample.ok()) << sample.status();
    samples.push_back(*std::move(sample));
  }
  ASSERT_NE(samples[0].tokens.size(), samples[1].tokens.size());
  std::vector<const TaacoModel::Sample*> pointers;
  for (const auto& s : samples) pointers.push_back(&s);
  nn::Matrix<float> storage;
  const auto packed = model->MakeBatch(pointers, 0, storage);
  const auto padded = model->MakeBatch(pointers, 40, storage);
  EXPECT_GT(padded.layout.num_rows, packed.layout.num_rows);
  nn::TaacoNetwork<float>::Output packed_out, padded_out;
  model->network().Forward(packed, 0.0, nullptr, packed_out);
  model->network().Forward(padded, 0.0, nullptr, padded_out);
  for (size_t s = 0; s < samples.size(); ++s) {
    nn::TaacoNetwork<float>::Output single;
    model->network().Forward(model->MakeBatch({pointers[s]}, 0, storage), 0.0,
                             nullptr, single);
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

TEST_F(TaacoModelTest, PaddedGradientsEqualPackedGradients) {
  ModelConfig config = OverfitConfig();
  config.max_epochs = 2;
  auto model = Trained(config);
  std::vector<TaacoModel::Sample> samples;
  for (int i : {0, 1, 2}) {
    auto sample =
        model->Featurize(points_[i].task, points_[i].state, user_.scores);
    ASSERT_TRUE(sample.ok());
    samples.push_back(*std::move(sample));
  }
  std::vector<const TaacoModel::Sample*> pointers;
  for (const auto& s : samples) pointers.push_back(&s);
  auto gradients = [&](int pad_to) {
    nn::Matrix<float> storage;
    auto batch = model->MakeBatch(pointers, pad_to, storage);
    batch.labels = {0, 2, 1};
    batch.explanation_positions = {{1}, {}, {2, 3}};
    batch.has_explanation = {1, 0, 1};
    for (auto* p : model->network().Params()) p->ZeroGrad();
    model->network().ForwardBackward(batch, 20.0, 0.0, nullptr);
    std::vector<nn::Matrix<float>> grads;
    for (auto* p : model->network().Params()) grads.push_back(p->grad);
    return grads;
  };
  const auto packed = gradients(0);
  const auto padded = gradients(50);
  ASSERT_EQ(packed.size(), padded.size());
  for (size_t i = 0; i < packed.size(); ++i) {
    const float scale = std::max(1.0f, packed[i].cwiseAbs().maxCoeff());
    EXPECT_LT((packed[i] - padded[i]).cwiseAbs().maxCoeff(), 1e-4f * scale)
        << model->network().Params()[i]->name;
  }
}

TEST_F(TaacoModelTest, MissingScoreAndWrongStateWidthAreErrors) {
  auto model = TaacoModel::Create(OverfitConfig(), user_.vocabulary, embedder_);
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
