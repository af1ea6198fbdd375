#include "common/core/model_config.h"

#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace taaco {

ModelConfig ModelConfig::Default() {
  // The member initializers are the default, chosen with taaco-eval on
  // personas A-D (README): feed-forward 128 and 100 epochs at lr 1e-3 train
  // 40 tasks in a few seconds; state augmentation, true-only state values
  // and a third layer are what make the model robust to the irrelevant
  // facts of a complete world state.
  return ModelConfig{};
}

ModelConfig ModelConfig::Paper() {
  ModelConfig config;
  config.layers = 2;
  config.heads = 2;
  config.state_true_only = false;
  config.ff_width = 2048;
  config.max_epochs = 1700;
  config.learning_rate = 1e-4;
  config.batch_size = 16;
  config.state_augmentation = 0.0;
  config.early_stop_patience = 0;
  return config;
}

std::string ModelConfig::ToString() const {
  return absl::StrCat(
      "part_width=", part_width, " heads=", heads, " layers=", layers,
      " ff_width=", ff_width, " dropout=", dropout,
      " use_concepts=", use_concepts ? 1 : 0, " max_epochs=", max_epochs,
      " learning_rate=", learning_rate, " batch_size=", batch_size,
      " explanation_weight=", explanation_weight,
      " state_augmentation=", state_augmentation,
      " state_true_only=", state_true_only ? 1 : 0,
      " early_stop_patience=", early_stop_patience,
      " cosine_decay=", cosine_decay ? 1 : 0, " seed=", seed);
}

absl::StatusOr<ModelConfig> ModelConfig::Parse(const std::string& text) {
  return ModelConfig().WithOverrides(text);
}

absl::StatusOr<ModelConfig> ModelConfig::WithOverrides(
    const std::string& text) const {
  ModelConfig config = *this;
  for (absl::string_view field : absl::StrSplit(text, ' ', absl::SkipEmpty())) {
    std::vector<absl::string_view> kv =
        absl::StrSplit(field, absl::MaxSplits('=', 1));
    if (kv.size() != 2) {
      return absl::InvalidArgumentError(
          absl::StrCat("config: bad field ", field));
    }
    const absl::string_view key = kv[0], value = kv[1];
    bool ok = true;
    int flag = 0;
    if (key == "part_width")
      ok = absl::SimpleAtoi(value, &config.part_width);
    else if (key == "heads")
      ok = absl::SimpleAtoi(value, &config.heads);
    else if (key == "layers")
      ok = absl::SimpleAtoi(value, &config.layers);
    else if (key == "ff_width")
      ok = absl::SimpleAtoi(value, &config.ff_width);
    else if (key == "dropout")
      ok = absl::SimpleAtod(value, &config.dropout);
    else if (key == "use_concepts") {
      ok = absl::SimpleAtoi(value, &flag);
      config.use_concepts = flag != 0;
    } else if (key == "max_epochs")
      ok = absl::SimpleAtoi(value, &config.max_epochs);
    else if (key == "learning_rate")
      ok = absl::SimpleAtod(value, &config.learning_rate);
    else if (key == "batch_size")
      ok = absl::SimpleAtoi(value, &config.batch_size);
    else if (key == "explanation_weight")
      ok = absl::SimpleAtod(value, &config.explanation_weight);
    else if (key == "state_augmentation")
      ok = absl::SimpleAtod(value, &config.state_augmentation);
    else if (key == "state_true_only") {
      ok = absl::SimpleAtoi(value, &flag);
      config.state_true_only = flag != 0;
    } else if (key == "early_stop_patience")
      ok = absl::SimpleAtoi(value, &config.early_stop_patience);
    else if (key == "cosine_decay") {
      ok = absl::SimpleAtoi(value, &flag);
      config.cosine_decay = flag != 0;
    } else if (key == "seed")
      ok = absl::SimpleAtoi(value, &config.seed);
    else
      return absl::InvalidArgumentError(
          absl::StrCat("config: unknown key ", key));
    if (!ok) {
      return absl::InvalidArgumentError(
          absl::StrCat("config: bad value for ", key));
    }
  }
  if (config.part_width <= 0 || config.heads <= 0 || config.layers <= 0 ||
      config.ff_width <= 0 || (3 * config.part_width) % config.heads != 0 ||
      config.batch_size <= 0 || config.max_epochs < 0 || config.dropout < 0 ||
      config.dropout >= 1) {
    return absl::InvalidArgumentError("config: values out of range");
  }
  return config;
}

}  // namespace taaco
